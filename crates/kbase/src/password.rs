//! Password hashing: argon2id with the crate's default parameters, stored as a PHC string
//! (`$argon2id$v=19$m=19456,t=2,p=1$salt$hash`), so the parameters travel with each hash and
//! can be raised later without breaking old ones.

use std::sync::OnceLock;

use argon2::password_hash::{phc::PasswordHash, PasswordHasher, PasswordVerifier};
use argon2::Argon2;

use crate::error::StoreError;

/// Longest password accepted, in bytes (argon2 itself takes more; this bounds the work an
/// attacker can ask for).
pub const MAX_PASSWORD_BYTES: usize = 1024;

/// Hashes `password` with a fresh random salt.
pub fn hash(password: &str) -> Result<String, StoreError> {
    if password.is_empty() || password.len() > MAX_PASSWORD_BYTES {
        return Err(StoreError::Invalid {
            what: "password",
            detail: format!("must be 1 to {MAX_PASSWORD_BYTES} bytes"),
        });
    }
    Argon2::default()
        .hash_password(password.as_bytes())
        .map(|h| h.to_string())
        .map_err(|e| StoreError::Hash(e.to_string()))
}

/// A fresh random password: 16 characters from a 32-letter alphabet without look-alikes
/// (80 bits), from the system's secure random source.
pub fn generate() -> String {
    const ALPHABET: &[u8; 32] = b"abcdefghjkmnpqrstuvwxyz23456789#";
    argon2::password_hash::generate_salt()
        .iter()
        .map(|b| ALPHABET[usize::from(*b) % 32] as char)
        .collect()
}

/// Whether `password` matches the PHC string `stored`. The hash comparison is constant-time
/// (argon2's `Output` compares so); an unparsable stored hash never matches.
pub fn verify(password: &str, stored: &str) -> bool {
    if password.len() > MAX_PASSWORD_BYTES {
        return false;
    }
    match PasswordHash::new(stored) {
        Ok(parsed) => Argon2::default()
            .verify_password(password.as_bytes(), &parsed)
            .is_ok(),
        Err(e) => {
            tracing::warn!("stored password hash is unreadable: {e}");
            false
        }
    }
}

/// Does the work of one verification against a hash no password matches, so that a login for
/// an unknown user takes as long as one with a wrong password.
pub fn verify_against_dummy(password: &str) {
    static DUMMY: OnceLock<String> = OnceLock::new();
    let dummy = DUMMY.get_or_init(|| hash("not a password: timing equaliser").unwrap_or_default());
    let _ = verify(password, dummy);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_password_verifies_wrong_does_not() {
        let h = hash("correct horse").unwrap();
        assert!(h.starts_with("$argon2id$v=19$m=19456,t=2,p=1$"), "{h}");
        assert!(verify("correct horse", &h));
        assert!(!verify("correct horsE", &h));
        assert!(!verify("", &h));
    }

    #[test]
    fn same_password_gets_different_salts() {
        assert_ne!(hash("pw").unwrap(), hash("pw").unwrap());
    }

    #[test]
    fn generated_passwords_are_long_and_distinct() {
        let a = generate();
        assert_eq!(a.chars().count(), 16);
        assert_ne!(a, generate());
        assert!(verify(&a, &hash(&a).unwrap()));
    }

    #[test]
    fn garbage_hash_never_matches() {
        assert!(!verify("x", "not a phc string"));
        assert!(!verify("x", ""));
    }

    #[test]
    fn empty_and_huge_passwords_are_refused() {
        assert!(hash("").is_err());
        assert!(hash(&"x".repeat(MAX_PASSWORD_BYTES + 1)).is_err());
    }
}
