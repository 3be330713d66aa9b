# The image indexed-job.yaml and merge-job.yaml run. From the repository root:
#
#   docker build -f deploy/k8s/Dockerfile -t registry.example/quadsim:0.1.0 .
#   docker push registry.example/quadsim:0.1.0
#
# (Dockerfile.dockerignore beside this file keeps target/ out of the build context.)
FROM rust:1.89-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p quadsim-trainer -p quadsim-sim-server -p quadsim-policy-runtime

FROM debian:bookworm-slim
# The figures that `trainer eval --out` writes need a TrueType font (plotters has none of its own).
RUN apt-get update \
 && apt-get install -y --no-install-recommends fonts-dejavu-core \
 && rm -rf /var/lib/apt/lists/*
# All three side by side: the trainer starts sim-server and policy-runtime from beside itself.
COPY --from=build /src/target/release/trainer /src/target/release/sim-server /src/target/release/policy-runtime /usr/local/bin/
COPY docs/reproduction/policies/*.json /opt/quadsim/policies/
CMD ["trainer", "--help"]
