//! The command-line convention both binaries follow: a bad argument is clap's message
//! (the problem and the argument first) on stderr and exit status 2; `--help` and
//! `--version` print as clap prints them. A command's input file is a flag that may
//! also be given as its argument: a policy file `--policy FILE` or `FILE`
//! ([`PolicyPath`]), run directories `--run DIR...` or `DIR...` ([`RunDirs`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// A policy file, as `--policy FILE` or as the command's argument.
#[derive(clap::Args, Clone, Debug)]
pub struct PolicyPath {
    /// The policy file (also taken as the command's argument, without --policy).
    #[arg(
        long = "policy",
        value_name = "FILE",
        required_unless_present = "policy_file"
    )]
    policy: Option<PathBuf>,
    #[arg(
        value_name = "FILE",
        id = "policy_file",
        conflicts_with = "policy",
        hide = true
    )]
    file: Option<PathBuf>,
}

impl PolicyPath {
    /// The file, however it was given.
    pub fn path(&self) -> &Path {
        self.policy
            .as_deref()
            .or(self.file.as_deref())
            .unwrap_or(Path::new(""))
    }
}

/// Run directories, as `--run DIR...` or as the command's arguments.
#[derive(clap::Args, Clone, Debug)]
pub struct RunDirs {
    /// The run directory (directories, for a command that takes several); also taken as
    /// the command's arguments, without --run.
    #[arg(
        long = "run",
        value_name = "DIR",
        num_args = 1..,
        required_unless_present = "run_dirs"
    )]
    run: Vec<PathBuf>,
    #[arg(value_name = "DIR", id = "run_dirs", hide = true)]
    dirs: Vec<PathBuf>,
}

impl RunDirs {
    /// Every directory given, flags first.
    pub fn paths(&self) -> Vec<PathBuf> {
        self.run.iter().chain(&self.dirs).cloned().collect()
    }

    /// The one directory of a command that takes one.
    ///
    /// # Errors
    /// More than one given (clap has made sure there is at least one).
    pub fn single(&self) -> Result<PathBuf, String> {
        match self.paths().as_slice() {
            [one] => Ok(one.clone()),
            many => Err(format!(
                "this command takes one run directory, not {}",
                many.len()
            )),
        }
    }
}

/// Parses the process's arguments into `C`, or says why not: `Err` carries the exit code
/// after the message (or the help) has been printed.
///
/// # Errors
/// An argument clap refuses (one line, status 2), or a request for help or the version
/// (printed in full, clap's status).
pub fn parse<C: clap::Parser>() -> Result<C, ExitCode> {
    C::try_parse().map_err(|e| {
        use clap::error::ErrorKind;
        match e.kind() {
            ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                let _ = e.print();
                ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2))
            }
            _ => {
                // clap's message whole: the problem and the argument on its first line,
                // then its usage hint
                eprint!("{e}");
                ExitCode::from(2)
            }
        }
    })
}

/// `println!` for the commands' output that survives a closed standard output (`| head
/// -1`, a reader that went away): the text is dropped and the command goes on to finish
/// its work (a training run its checkpoint), where `println!` would panic.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stdout(), $($arg)*);
    }};
}
