//! JSON error messages that name the field: serde_json reports some errors (a number out of
//! range such as `1e400`) by line and column only; a minimal scan of the text's structure finds
//! the key path at that position.

/// serde_json's message, with the path of the field it failed in when serde does not name it
/// (a number out of range such as `1e400` is reported by position only).
pub fn json_error_with_field(text: &str, e: &serde_json::Error) -> String {
    let message = e.to_string();
    if e.line() == 0 || message.contains("field `") {
        return message;
    }
    match json_path_at(text, e.line(), e.column()) {
        Some(path) if !path.is_empty() => format!("field '{path}': {message}"),
        _ => message,
    }
}

/// The key path (`servo.kp_nm_per_rad`, `stand_q_joint[1]`) of the value at `line`:`column`
/// (1-based, as serde_json reports) of a JSON text, from a minimal scan of its structure.
pub fn json_path_at(text: &str, line: usize, column: usize) -> Option<String> {
    enum Frame {
        Object(Option<String>),
        Array(usize),
    }
    let offset = text
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum::<usize>()
        + column.saturating_sub(1);
    let bytes = text.as_bytes();
    let mut stack: Vec<Frame> = Vec::new();
    let mut i = 0;
    let mut last_string: Option<String> = None;
    while i < bytes.len().min(offset) {
        match bytes[i] {
            b'"' => {
                let start = i + 1;
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    if bytes[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
                last_string = text.get(start..i.min(text.len())).map(str::to_owned);
            }
            b'{' => stack.push(Frame::Object(None)),
            b'[' => stack.push(Frame::Array(0)),
            b'}' | b']' => {
                stack.pop();
            }
            b':' => {
                if let Some(Frame::Object(key)) = stack.last_mut() {
                    *key = last_string.take();
                }
            }
            b',' => match stack.last_mut() {
                Some(Frame::Array(n)) => *n += 1,
                Some(Frame::Object(key)) => *key = None,
                None => {}
            },
            _ => {}
        }
        i += 1;
    }
    let mut path = String::new();
    for f in &stack {
        match f {
            Frame::Object(Some(k)) => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
            }
            Frame::Object(None) => {}
            Frame::Array(n) => path.push_str(&format!("[{n}]")),
        }
    }
    Some(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_path_at_a_position_names_keys_and_indices() {
        let text = "{\"servo\": {\"kp\": 1, \"kd\": 1e400}, \"q\": [0, 1e400]}";
        let at = |needle: &str, nth: usize| {
            let i = text.match_indices(needle).nth(nth).unwrap().0;
            json_path_at(text, 1, i + 1).unwrap()
        };
        assert_eq!(at("1e400", 0), "servo.kd");
        assert_eq!(at("1e400", 1), "q[1]");
        assert_eq!(at("0, 1e400", 0), "q[0]");
    }

    #[test]
    fn an_error_without_a_field_gets_its_path() {
        let text = "{\"servo\": {\n  \"kd\": 1e400}}";
        let e = serde_json::from_str::<serde_json::Value>(text).unwrap_err();
        let m = json_error_with_field(text, &e);
        assert!(m.starts_with("field 'servo.kd': "), "{m}");
    }
}
