//! The command-line convention both binaries follow: a bad argument is clap's message
//! (the problem and the argument first) on stderr and exit status 2; `--help` and `--version` print as clap prints them.

use std::process::ExitCode;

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
