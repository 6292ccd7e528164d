//! The first launch's accounts. The launcher makes them itself, before the kbase agent starts,
//! so that a generated admin password is printed once, on the launcher's console (the kbase
//! agent then finds them made).

use umr_config::SystemConfig;

/// Creates the accounts the config asks for that the kbase does not have yet, and prints what
/// was made.
pub fn first_launch_accounts(cfg: &SystemConfig) -> anyhow::Result<()> {
    let ac = umr_kbase::agent::AgentConfig::from_system(cfg).map_err(anyhow::Error::msg)?;
    if let Some(dir) = ac.db.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut store = umr_kbase::store::Store::open(&ac.db)?;
    for account in store.ensure_accounts(&ac.demo_users, ac.admin_user.as_deref())? {
        println!(
            "{}",
            announcement(&account.name, account.generated_password.as_deref())
        );
    }
    Ok(())
}

/// What the console says of a new account: a generated password is shown this once.
fn announcement(name: &str, generated_password: Option<&str>) -> String {
    match generated_password {
        Some(pw) => format!(
            "created admin account {name:?} with password {pw} (shown once; change it with \
             `umr user passwd {name}`)"
        ),
        None => format!("created demo account {name:?} (its password is its name)"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_admin_password_is_shown_with_how_to_change_it() {
        assert_eq!(
            announcement("admin", Some("x7")),
            "created admin account \"admin\" with password x7 (shown once; change it with \
             `umr user passwd admin`)"
        );
        assert_eq!(
            announcement("alice", None),
            "created demo account \"alice\" (its password is its name)"
        );
    }
}
