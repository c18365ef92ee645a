//! Words and text in messages: counts with their plural, and file content made safe to print.

use std::borrow::Cow;
use std::fmt::Write;

/// "1 rigid body", "5 rigid bodies": `count` with the noun's singular or plural.
pub fn count(n: usize, singular: &str, plural: &str) -> String {
    format!("{n} {}", if n == 1 { singular } else { plural })
}

/// `text` with every control character but the line feed written as its escape (`\t`, `\r`,
/// `\u{1b}`), so a message quoting a line of a file shows what the file holds, and a tab or an
/// escape sequence in it cannot misalign or recolour the terminal.
pub fn printable(text: &str) -> Cow<'_, str> {
    if !text.chars().any(|c| c.is_control() && c != '\n') {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if c.is_control() && c != '\n' {
            write!(out, "{}", c.escape_default()).expect("writing to a String");
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_take_the_plural_and_control_characters_their_escapes() {
        assert_eq!(count(1, "rigid body", "rigid bodies"), "1 rigid body");
        assert_eq!(count(5, "rigid body", "rigid bodies"), "5 rigid bodies");
        assert_eq!(count(0, "piece", "pieces"), "0 pieces");
        assert_eq!(printable("Frame\tTime\r\n\u{1b}[31mX"), "Frame\\tTime\\r\n\\u{1b}[31mX");
        assert!(matches!(printable("plain, ünïcode"), Cow::Borrowed(_)));
    }
}
