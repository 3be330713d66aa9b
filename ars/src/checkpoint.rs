//! The training checkpoint: its container kind, and naming what a resumed run's settings
//! changed.

use rollouts::container::Kind;
use serde::Serialize;

/// Training checkpoints.
pub const CHECKPOINT: Kind = Kind {
    magic: *b"QSIMCKPT",
    // 3: the plan's action pipeline, friction range and normalizer settings; the normalizer's
    // raw slots.
    version: 3,
    name: "checkpoint",
    max_bytes: 256 << 20,
};

/// The leaves where two JSON values differ, as `path: checkpoint A, now B` (at most 8, then a
/// count), for messages that must name the setting and both values.
pub fn differences(old: &serde_json::Value, new: &serde_json::Value) -> Vec<String> {
    fn walk(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
        use serde_json::Value;
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(
                        &p,
                        x.get(k).unwrap_or(&Value::Null),
                        y.get(k).unwrap_or(&Value::Null),
                        out,
                    );
                }
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                for (i, (u, v)) in x.iter().zip(y).enumerate() {
                    walk(&format!("{path}[{i}]"), u, v, out);
                }
            }
            _ if a != b => {
                let name = if path.is_empty() { "value" } else { path };
                out.push(format!("{name}: checkpoint {a}, now {b}"));
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk("", old, new, &mut out);
    if out.len() > 8 {
        let more = out.len() - 8;
        out.truncate(8);
        out.push(format!("and {more} more"));
    }
    out
}

/// Pushes `name: <differences>` onto `what` when `old` and `new` differ (see
/// [`differences`]).
pub fn name_differences<T: Serialize>(what: &mut Vec<String>, name: &str, old: &T, new: &T) {
    let json = |v: &T| serde_json::to_value(v).unwrap_or(serde_json::Value::Null);
    let d = differences(&json(old), &json(new));
    if !d.is_empty() {
        what.push(format!("{name}: {}", d.join("; ")));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differences_name_each_leaf_with_both_values() {
        use serde_json::json;
        let d = |a, b| differences(&a, &b);
        assert_eq!(
            d(
                json!({"ars": {"seed": 1, "noise": 0.03}, "obs": "imu"}),
                json!({"ars": {"seed": 2, "noise": 0.03}, "obs": "imu"})
            ),
            ["ars.seed: checkpoint 1, now 2"]
        );
        assert_eq!(
            d(json!({"q": [1, 2, 3]}), json!({"q": [1, 5, 3]})),
            ["q[1]: checkpoint 2, now 5"]
        );
        // Arrays of other lengths differ as a whole; a missing key is null.
        assert_eq!(
            d(json!({"q": [1]}), json!({"q": [1, 2]})),
            ["q: checkpoint [1], now [1,2]"]
        );
        assert_eq!(d(json!({"a": 1}), json!({})), ["a: checkpoint 1, now null"]);
        assert_eq!(d(json!(1), json!(2)), ["value: checkpoint 1, now 2"]);
        assert!(d(json!({"a": [1, {"b": 2}]}), json!({"a": [1, {"b": 2}]})).is_empty());
        // At most 8, then a count.
        let many = |n: u64, v: u64| {
            serde_json::Value::Object((0..n).map(|i| (format!("k{i}"), json!(v))).collect())
        };
        assert_eq!(d(many(8, 0), many(8, 1)).len(), 8);
        let ten = d(many(10, 0), many(10, 1));
        assert_eq!(ten.len(), 9);
        assert_eq!(ten[8], "and 2 more");
    }
}
