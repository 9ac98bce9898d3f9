//! Quoting for the commands rollcli prints (the resume command, a lock's holder), so
//! that they can be pasted into a POSIX shell as they are.

/// `s` as one word of a POSIX shell: unchanged when it has only safe characters, else
/// in single quotes (a `'` inside written as `'\''`).
pub fn quote(s: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c);
    if !s.is_empty() && s.chars().all(safe) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::quote;

    #[test]
    fn words_with_shell_characters_are_single_quoted() {
        assert_eq!(quote("wave.omega=0.8"), "wave.omega=0.8");
        assert_eq!(quote("wave.omega=[0.6, 0.8]"), "'wave.omega=[0.6, 0.8]'");
        assert_eq!(quote("it's"), "'it'\\''s'");
        assert_eq!(quote(""), "''");
        assert_eq!(quote("$HOME"), "'$HOME'");
    }
}
