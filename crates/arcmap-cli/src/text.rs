//! Text that reaches a terminal or a file name from input.

/// `s` with every control character (C0, DEL, C1) written as a `\u{..}`
/// escape, so that a name from a log or a world file cannot move the
/// cursor, recolour the terminal or hide text when printed.
pub fn printable(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_control() {
            out.extend(c.escape_unicode());
        } else {
            out.push(c);
        }
    }
    out
}

/// `name` made safe as one file-name component: letters, digits, `-`, `_`
/// and `.` are kept, anything else (path separators, control characters,
/// spaces) becomes `_`; leading dots are replaced too, so the result is
/// never hidden, `.` or `..`; an empty result is `world`.
pub fn file_name_part(name: &str) -> String {
    let mut out: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let dots = out.len() - out.trim_start_matches('.').len();
    out.replace_range(..dots, &"_".repeat(dots));
    if out.is_empty() {
        out.push_str("world");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped() {
        assert_eq!(printable("a\u{1b}[31mb\n"), "a\\u{1b}[31mb\\u{a}");
        assert_eq!(printable("room1 é"), "room1 é");
        assert_eq!(printable("\u{9b}x\u{7f}"), "\\u{9b}x\\u{7f}");
    }

    #[test]
    fn file_names_stay_in_their_folder() {
        assert_eq!(file_name_part("room1"), "room1");
        assert_eq!(file_name_part("../x"), "___x");
        assert_eq!(file_name_part("a/b\\c d"), "a_b_c_d");
        assert_eq!(file_name_part(".."), "__");
        assert_eq!(file_name_part(".hidden"), "_hidden");
        assert_eq!(file_name_part(""), "world");
        assert_eq!(file_name_part("x\u{1b}y"), "x_y");
    }
}
