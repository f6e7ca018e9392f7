//! The secret files `[link]` names (`link.credential_file`, `link.ground_credential_file`,
//! `link.token_file`), read and checked the one way both `keepsight check` and the link
//! service at start read them: a regular file of the current user that nobody else may read,
//! holding exactly what the key asks for.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::Path;

/// A `user:password` credential (Zenoh's user-password authentication).
#[derive(Clone, PartialEq, Eq)]
pub struct UserPassword {
    /// The user name; Zenoh's access control tells roles apart by it.
    pub user: String,
    /// The password.
    pub password: String,
}

impl std::fmt::Debug for UserPassword {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print the password.
        write!(f, "UserPassword(user {})", self.user)
    }
}

/// The effective user id of this process.
fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// Checks that a secret file is a regular file owned by the current user that neither its
/// group nor others may read or write (mode 0600 or stricter); returns its text.
pub fn read_secret_file(path: &Path) -> Result<String, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{}: not a regular file", path.display()));
    }
    if meta.uid() != euid() {
        return Err(format!(
            "{}: owned by uid {}, not by you (uid {}); a secret must belong to the user that \
             runs keepsight",
            path.display(),
            meta.uid(),
            euid()
        ));
    }
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(format!(
            "{}: readable by group or others (mode {mode:04o}); `chmod 600` it",
            path.display()
        ));
    }
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Parses the text of a credential file: exactly one non-empty line `user:password`, both
/// parts non-empty and without spaces (Zenoh trims them, so `a :b` and `a:b` would be one
/// user).
pub fn parse_credential(text: &str) -> Result<UserPassword, String> {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let [line] = lines.as_slice() else {
        return Err(format!(
            "expected one line `user:password`, found {} non-empty lines",
            lines.len()
        ));
    };
    let bad = |what: &str| Err(format!("expected one line `user:password`; {what}"));
    let Some((user, password)) = line.split_once(':') else {
        return bad("the line has no `:`");
    };
    if user.is_empty() || password.is_empty() {
        return bad("the user or the password is empty");
    }
    if line.chars().any(char::is_whitespace) {
        return bad("the line holds white space");
    }
    Ok(UserPassword {
        user: user.to_owned(),
        password: password.to_owned(),
    })
}

/// Reads and checks a credential file ([`read_secret_file`], then [`parse_credential`]).
pub fn read_credential_file(path: &Path) -> Result<UserPassword, String> {
    let text = read_secret_file(path)?;
    parse_credential(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Reads and checks a run-token file: 32 hexadecimal digits (white space around them is
/// ignored); returns the digits.
pub fn read_token_file(path: &Path) -> Result<String, String> {
    let text = read_secret_file(path)?;
    let digits = text.trim();
    if digits.len() != 32 || !digits.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(format!(
            "{}: expected 32 hexadecimal digits (e.g. `openssl rand -hex 16`)",
            path.display()
        ));
    }
    Ok(digits.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn private(dir: &Path, name: &str, text: &str, mode: u32) -> std::path::PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        path
    }

    #[test]
    fn a_credential_is_one_user_password_line() {
        let c = parse_credential("robot:s3cret\n").unwrap();
        assert_eq!((c.user.as_str(), c.password.as_str()), ("robot", "s3cret"));
        assert!(!format!("{c:?}").contains("s3cret"), "never printed");
        assert_eq!(
            parse_credential("\n  \nrobot:pw\n\n").unwrap().user,
            "robot"
        );
        for (bad, why) in [
            ("", "found 0"),
            ("a:b\nc:d\n", "found 2"),
            ("no-colon", "no `:`"),
            (":pw", "empty"),
            ("user:", "empty"),
            ("us er:pw", "white space"),
        ] {
            let e = parse_credential(bad).unwrap_err();
            assert!(e.contains(why), "{bad:?}: {e}");
        }
    }

    #[test]
    fn a_secret_file_is_private_regular_and_the_users_own() {
        let dir = tempfile::tempdir().unwrap();
        let open = private(dir.path(), "open", "robot:pw\n", 0o644);
        let e = read_credential_file(&open).unwrap_err();
        assert!(
            e.contains("readable by group or others") && e.contains("0644"),
            "{e}"
        );
        let ok = private(dir.path(), "ok", "robot:pw\n", 0o600);
        assert_eq!(read_credential_file(&ok).unwrap().user, "robot");
        let e = read_credential_file(dir.path()).unwrap_err();
        assert!(e.contains("not a regular file"), "{e}");
        assert!(read_credential_file(&dir.path().join("missing")).is_err());
        let two = private(dir.path(), "two", "a:b\nc:d\n", 0o600);
        let e = read_credential_file(&two).unwrap_err();
        assert!(e.contains("two") && e.contains("one line"), "{e}");
        let token = private(
            dir.path(),
            "token",
            "0123456789abcdef0123456789ABCDEF\n",
            0o600,
        );
        assert_eq!(read_token_file(&token).unwrap().len(), 32);
        let short = private(dir.path(), "short", "0123\n", 0o600);
        assert!(
            read_token_file(&short)
                .unwrap_err()
                .contains("32 hexadecimal")
        );
    }

    #[test]
    fn a_secret_of_another_user_is_refused() {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            eprintln!("not root: cannot give a file to another user; skipped");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let path = private(dir.path(), "theirs", "robot:pw\n", 0o600);
        std::os::unix::fs::chown(&path, Some(65534), None).unwrap();
        let e = read_credential_file(&path).unwrap_err();
        assert!(e.contains("owned by uid 65534"), "{e}");
    }
}
