//! The kbase's users: adding, changing and removing accounts (passwords stored as argon2id
//! hashes, [`crate::password`]), the first launch's accounts, and checking a login.

use rusqlite::{params, OptionalExtension};
use umr_msgs::kbase::{AuthReply, UserInfo};

use super::{check_user_name, not_found, wall_ms, Context, Result, Store, StoreError};
use crate::password;

impl Store {
    /// Adds a user with an argon2id hash of `password`.
    pub fn add_user(&mut self, name: &str, password: &str, admin: bool, demo: bool) -> Result<()> {
        check_user_name(name)?;
        let hash = password::hash(password)?;
        let tx = self.write_tx()?;
        let exists: bool = tx
            .query_row(
                "SELECT EXISTS (SELECT 1 FROM users WHERE name = ?1)",
                [name],
                |r| r.get(0),
            )
            .ctx(|| "looking up user".into())?;
        if exists {
            return Err(StoreError::UserExists(name.to_string()));
        }
        tx.execute(
            "INSERT INTO users (name, password_hash, admin, demo, created_ms) VALUES (?1, ?2, ?3, ?4, ?5)",
            params![name, hash, admin, demo, wall_ms()],
        )
        .ctx(|| format!("adding user {name:?}"))?;
        tx.commit().ctx(|| "committing new user".into())
    }

    /// Replaces a user's password.
    pub fn set_password(&mut self, name: &str, password: &str) -> Result<()> {
        let hash = password::hash(password)?;
        let tx = self.write_tx()?;
        let n = tx
            .execute(
                "UPDATE users SET password_hash = ?2 WHERE name = ?1",
                params![name, hash],
            )
            .ctx(|| format!("setting password of {name:?}"))?;
        if n == 0 {
            return Err(not_found("user", name));
        }
        tx.commit().ctx(|| "committing password".into())
    }

    /// Removes a user (their bookings stay, as history).
    pub fn remove_user(&mut self, name: &str) -> Result<()> {
        let tx = self.write_tx()?;
        let n = tx
            .execute("DELETE FROM users WHERE name = ?1", [name])
            .ctx(|| format!("removing user {name:?}"))?;
        if n == 0 {
            return Err(not_found("user", name));
        }
        tx.commit().ctx(|| "committing user removal".into())
    }

    /// Creates the accounts a config asks for at first launch, leaving existing ones alone:
    /// each demo account with its name as password, and the admin account with a generated
    /// password, returned (it is shown once, never stored in clear).
    pub fn ensure_accounts(
        &mut self,
        demo: &[String],
        admin: Option<&str>,
    ) -> Result<Vec<CreatedAccount>> {
        let existing: std::collections::HashSet<String> =
            self.users()?.into_iter().map(|u| u.name).collect();
        let mut created = vec![];
        for name in demo {
            if !existing.contains(name) {
                self.add_user(name, name, false, true)?;
                created.push(CreatedAccount {
                    name: name.clone(),
                    admin: false,
                    generated_password: None,
                });
            }
        }
        if let Some(name) = admin {
            if !existing.contains(name) {
                let pw = password::generate();
                self.add_user(name, &pw, true, false)?;
                created.push(CreatedAccount {
                    name: name.to_string(),
                    admin: true,
                    generated_password: Some(pw),
                });
            }
        }
        Ok(created)
    }

    pub fn users(&self) -> Result<Vec<UserInfo>> {
        let mut st = self
            .conn
            .prepare("SELECT name, admin, demo, created_ms FROM users ORDER BY name")
            .ctx(|| "listing users".into())?;
        let rows = st
            .query_map([], |r| {
                Ok(UserInfo {
                    name: r.get(0)?,
                    admin: r.get(1)?,
                    demo: r.get(2)?,
                    created_ms: r.get(3)?,
                })
            })
            .and_then(|rows| rows.collect())
            .ctx(|| "listing users".into());
        rows
    }

    /// Checks a name and password. An unknown user costs the same hashing work as a wrong
    /// password and gets the same answer, so neither timing nor reply tells them apart.
    pub fn authenticate(&self, name: &str, password: &str) -> Result<AuthReply> {
        let row: Option<(String, bool)> = self
            .conn
            .query_row(
                "SELECT password_hash, admin FROM users WHERE name = ?1",
                [name],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()
            .ctx(|| "looking up user".into())?;
        Ok(match row {
            Some((hash, admin)) if password::verify(password, &hash) => AuthReply::Accepted {
                name: name.to_string(),
                admin,
            },
            Some(_) => AuthReply::Refused,
            None => {
                password::verify_against_dummy(password);
                AuthReply::Refused
            }
        })
    }
}

/// An account [`Store::ensure_accounts`] made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CreatedAccount {
    pub name: String,
    pub admin: bool,
    /// The admin's generated password (demo passwords are their names).
    pub generated_password: Option<String>,
}
