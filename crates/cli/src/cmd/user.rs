//! `umr user`: manage web accounts in the kbase file directly (the kbase agent may be running:
//! SQLite's locking keeps both consistent).
//!
//! Passwords come from the terminal (typed twice, not echoed) or, with `--password-stdin`, from
//! the first line of standard input — never from the command line, where `ps` would show them.

use std::io::{BufRead, IsTerminal};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use umr_kbase::Store;

/// Where the kbase file is: `--db FILE`, or `--data-dir DIR` (the file `DIR/kbase.sqlite`).
#[derive(Args, Debug, Clone)]
pub struct DbArgs {
    /// The kbase file.
    #[arg(long, global = true, conflicts_with = "data_dir", env = "UMR_KBASE_DB")]
    db: Option<PathBuf>,
    /// The system's data directory (holds kbase.sqlite).
    #[arg(long, global = true, env = "UMR_DATA_DIR", default_value = "data")]
    data_dir: PathBuf,
}

impl DbArgs {
    pub fn path(&self) -> PathBuf {
        match &self.db {
            Some(p) => p.clone(),
            None => umr_kbase::db_path(&self.data_dir),
        }
    }

    /// Opens the kbase; `create` makes the file (and its directory) when missing.
    pub fn open(&self, create: bool) -> anyhow::Result<Store> {
        let path = self.path();
        if !path.exists() {
            if !create {
                bail!(
                    "no kbase at {} (give --db FILE or --data-dir DIR; `umr user add` creates one)",
                    path.display()
                );
            }
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
        }
        Ok(Store::open(&path)?)
    }
}

#[derive(Args)]
pub struct UserArgs {
    #[command(flatten)]
    db: DbArgs,
    #[command(subcommand)]
    command: UserCommand,
}

#[derive(Subcommand)]
enum UserCommand {
    /// Add an account.
    Add {
        name: String,
        /// May see and cancel every booking, and manage robots.
        #[arg(long)]
        admin: bool,
        /// Mark it as a demo account.
        #[arg(long)]
        demo: bool,
        /// Read the password from the first line of standard input.
        #[arg(long)]
        password_stdin: bool,
    },
    /// Change an account's password.
    Passwd {
        name: String,
        #[arg(long)]
        password_stdin: bool,
    },
    /// Remove an account (its bookings stay, as history).
    Remove { name: String },
    /// List the accounts.
    List {
        /// As JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(args: UserArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        UserCommand::Add {
            name,
            admin,
            demo,
            password_stdin,
        } => {
            // Check the name before asking for a password.
            if !umr_msgs::keys::valid_id(&name) {
                bail!(
                    "user name {name:?} is invalid: use 1 to 64 ASCII letters, digits, '-' or '_'"
                );
            }
            let mut store = args.db.open(true)?;
            if store.users()?.iter().any(|u| u.name == name) {
                bail!("user {name:?} already exists (use `umr user passwd {name}`)");
            }
            let pw = read_password(password_stdin, &format!("password for {name}"))?;
            store.add_user(&name, &pw, admin, demo)?;
            eprintln!(
                "added {}{name} to {}",
                if admin { "admin " } else { "" },
                store.path().display()
            );
        }
        UserCommand::Passwd {
            name,
            password_stdin,
        } => {
            let mut store = args.db.open(false)?;
            if !store.users()?.iter().any(|u| u.name == name) {
                bail!("no user {name:?} in {}", store.path().display());
            }
            let pw = read_password(password_stdin, &format!("new password for {name}"))?;
            store.set_password(&name, &pw)?;
            eprintln!("password of {name} changed");
        }
        UserCommand::Remove { name } => {
            let mut store = args.db.open(false)?;
            store.remove_user(&name)?;
            eprintln!("removed {name}");
        }
        UserCommand::List { json } => {
            let store = args.db.open(false)?;
            let users = store.users()?;
            if json {
                println!("{}", serde_json::to_string_pretty(&users)?);
            } else {
                println!("{:<24} {:<6} {:<5}", "NAME", "ADMIN", "DEMO");
                for u in &users {
                    println!(
                        "{:<24} {:<6} {:<5}",
                        u.name,
                        if u.admin { "yes" } else { "no" },
                        if u.demo { "yes" } else { "no" }
                    );
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn read_password(from_stdin: bool, prompt: &str) -> anyhow::Result<String> {
    let pw = if from_stdin {
        let mut line = String::new();
        std::io::stdin()
            .lock()
            .read_line(&mut line)
            .context("reading the password from standard input")?;
        line.trim_end_matches(['\n', '\r']).to_string()
    } else {
        if !std::io::stdin().is_terminal() {
            bail!("standard input is not a terminal: pass --password-stdin to read the password from it");
        }
        let first = rpassword::prompt_password(format!("{prompt}: "))?;
        let again = rpassword::prompt_password("again: ")?;
        if first != again {
            bail!("the two passwords differ; nothing changed");
        }
        first
    };
    if pw.is_empty() {
        bail!("empty password; nothing changed");
    }
    Ok(pw)
}
