/* Runs the controller core through its C API on a vectors file (`trainer export TRACE --format
 * vectors`) and compares every step's joint targets bit for bit with the ones the Rust
 * controller gave when the trace was recorded. Exits 0 when all are identical, 1 on the first
 * difference (printed), 2 on a bad file or a refused blob.
 *
 * With --report (for the f32 build): runs every step on the recorded readings without stopping
 * and, instead of failing, prints how many steps differ by more than 1e-3 rad in some target
 * and the largest |difference| of the other steps.
 *
 * Also checks that corrupt blobs are refused with a status: one with a flipped byte, one cut
 * short, one of another version, and random bytes.
 *
 * The vectors file: "QSCV", u32 version 1, u32 blob length, the blob, u32 steps, u32
 * sizeof(QsSensors), then per step a QsSensors and 12 doubles (little-endian). */
#include "quadsim_controller.h"

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static uint32_t read_u32(FILE *f, const char *what, const char *path) {
    uint8_t b[4];
    if (fread(b, 1, 4, f) != 4) {
        fprintf(stderr, "%s: truncated at %s\n", path, what);
        exit(2);
    }
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

/* A controller state in static storage, aligned for any scalar. */
static _Alignas(16) unsigned char state_mem[1 << 14];

static QsController *state(void) { return (QsController *)state_mem; }

static int expect_refused(const uint8_t *blob, size_t len, QsStatus want, const char *what) {
    QsStatus s = qs_controller_init(state(), sizeof state_mem, blob, len);
    if (s != want) {
        fprintf(stderr, "corrupt blob (%s): status %d (%s), expected %d (%s)\n", what, (int)s,
                qs_status_str(s), (int)want, qs_status_str(want));
        return 1;
    }
    /* A state whose init failed is refused, never run. */
    QsSensors zero;
    memset(&zero, 0, sizeof zero);
    double q[QS_NUM_JOINTS];
    if (qs_controller_step(state(), &zero, q) != QsStatus_NotInitialised) {
        fprintf(stderr, "corrupt blob (%s): step on a failed state was not refused\n", what);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv) {
    int report = argc == 3 && strcmp(argv[2], "--report") == 0;
    if (argc != 2 && !report) {
        fprintf(stderr, "usage: %s VECTORS.qsv [--report]\n", argv[0]);
        return 2;
    }
    const char *path = argv[1];
    double max_small = 0.0, max_large = 0.0;
    uint32_t differing = 0, large = 0;
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        return 2;
    }
    char magic[4];
    if (fread(magic, 1, 4, f) != 4 || memcmp(magic, "QSCV", 4) != 0) {
        fprintf(stderr, "%s: not a quadsim vectors file\n", path);
        return 2;
    }
    uint32_t version = read_u32(f, "version", path);
    if (version != 1) {
        fprintf(stderr, "%s: vectors format %" PRIu32 ", this program reads 1\n", path, version);
        return 2;
    }
    uint32_t blob_len = read_u32(f, "blob length", path);
    uint8_t *blob = malloc(blob_len);
    if (!blob || fread(blob, 1, blob_len, f) != blob_len) {
        fprintf(stderr, "%s: truncated in the blob\n", path);
        return 2;
    }
    uint32_t steps = read_u32(f, "step count", path);
    uint32_t sensors_size = read_u32(f, "reading size", path);
    if (sensors_size != sizeof(QsSensors)) {
        fprintf(stderr, "%s: readings of %" PRIu32 " bytes, QsSensors has %zu\n", path,
                sensors_size, sizeof(QsSensors));
        return 2;
    }
    if (qs_controller_size() > sizeof state_mem || qs_controller_align() > 16) {
        fprintf(stderr, "state needs %zu bytes aligned to %zu\n", qs_controller_size(),
                qs_controller_align());
        return 2;
    }

    int bad = 0;
    uint8_t *copy = malloc(blob_len);
    memcpy(copy, blob, blob_len);
    copy[blob_len / 2] ^= 0x10;
    bad |= expect_refused(copy, blob_len, QsStatus_BlobChecksum, "one flipped byte");
    bad |= expect_refused(blob, blob_len - 9, QsStatus_BlobLength, "cut short");
    bad |= expect_refused(blob, 7, QsStatus_BlobTooShort, "7 bytes");
    memcpy(copy, blob, blob_len);
    copy[4] = 99;
    bad |= expect_refused(copy, blob_len, QsStatus_BlobVersion, "version 99");
    srand(1);
    for (uint32_t i = 0; i < blob_len; i++) copy[i] = (uint8_t)rand();
    bad |= expect_refused(copy, blob_len, QsStatus_BlobMagic, "random bytes");
    bad |= qs_controller_init(NULL, 0, blob, blob_len) != QsStatus_NullPointer;
    bad |= qs_controller_init((QsController *)(state_mem + 1), sizeof state_mem - 1, blob,
                              blob_len) != QsStatus_BadMemory;
    free(copy);
    if (bad) return 1;

    QsStatus s = qs_controller_init(state(), sizeof state_mem, blob, blob_len);
    if (s != QsStatus_Ok) {
        fprintf(stderr, "%s: blob refused: %s\n", path, qs_status_str(s));
        return 2;
    }
    qs_controller_reset(state());
    for (uint32_t k = 0; k < steps; k++) {
        QsSensors reading;
        double want[QS_NUM_JOINTS], got[QS_NUM_JOINTS];
        if (fread(&reading, sizeof reading, 1, f) != 1 || fread(want, sizeof want, 1, f) != 1) {
            fprintf(stderr, "%s: truncated at step %" PRIu32 " of %" PRIu32 "\n", path, k, steps);
            return 2;
        }
        s = qs_controller_step(state(), &reading, got);
        if (s != QsStatus_Ok) {
            fprintf(stderr, "%s: step %" PRIu32 ": %s\n", path, k, qs_status_str(s));
            return 1;
        }
        if (report) {
            double d = 0.0;
            for (int j = 0; j < QS_NUM_JOINTS; j++) d = fmax(d, fabs(want[j] - got[j]));
            differing += memcmp(want, got, sizeof want) != 0;
            if (d > 1e-3) {
                large++;
                max_large = fmax(max_large, d);
            } else {
                max_small = fmax(max_small, d);
            }
            continue;
        }
        if (memcmp(want, got, sizeof want) != 0) {
            for (int j = 0; j < QS_NUM_JOINTS; j++) {
                if (memcmp(&want[j], &got[j], sizeof(double)) != 0) {
                    fprintf(stderr, "%s: step %" PRIu32 " joint %d: C API %.17g, trace %.17g\n",
                            path, k, j, got[j], want[j]);
                }
            }
            return 1;
        }
    }
    fclose(f);
    free(blob);
    if (report) {
        printf("%s: %" PRIu32 " steps on the recorded readings, %" PRIu32 " with a differing "
               "target; %" PRIu32 " differ by more than 1e-3 rad (largest %.3g rad), the others "
               "by at most %.3g rad\n",
               path, steps, differing, large, max_large, max_small);
        return 0;
    }
    printf("%s: %" PRIu32 " steps, every joint target bit-identical (space %u, state %zu bytes, "
           "blob %" PRIu32 " bytes)\n",
           path, steps, (unsigned)qs_controller_space(state()), qs_controller_size(), blob_len);
    return 0;
}
