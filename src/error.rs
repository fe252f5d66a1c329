//! Typed errors of the library. The CLI renders them once, with their cause chain.

use std::path::PathBuf;

/// Everything that can go wrong in swimnet that a user can cause or must know about.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A config file (or a default config) is malformed or holds an invalid value.
    #[error("{file}: {message}")]
    Config { file: String, message: String },

    /// A mesh (generated or read) is unusable.
    #[error("{source_name}: {message}")]
    Mesh {
        source_name: String,
        message: String,
    },

    /// A network file is malformed; `line` is 1-based (0 when not tied to a line).
    #[error("{}", fmt_file_line(file, *line, message))]
    Network {
        file: String,
        line: usize,
        message: String,
    },

    /// A physical parameter given on the command line or by the library caller is invalid.
    #[error("invalid {name}: {message}")]
    Invalid { name: String, message: String },

    /// A linear solve failed or produced non-finite numbers.
    #[error("solve failed: {0}")]
    Solve(String),

    /// The GPU could not be opened, was lost, or a transfer or wait on it failed.
    #[error("GPU failure: {0}")]
    Gpu(String),

    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn fmt_file_line(file: &str, line: usize, message: &str) -> String {
    if line > 0 {
        format!("{file}, line {line}: {message}")
    } else {
        format!("{file}: {message}")
    }
}

impl Error {
    /// The same error with `context` (where or when it happened) put before its message,
    /// without wrapping it a second time ("solve failed: at t = …: the anchor forces …").
    pub(crate) fn context(self, context: &str) -> Self {
        match self {
            Error::Solve(m) => Error::Solve(format!("{context}: {m}")),
            Error::Gpu(m) => Error::Gpu(format!("{context}: {m}")),
            Error::Config { file, message } => Error::Config {
                file,
                message: format!("{context}: {message}"),
            },
            Error::Invalid { name, message } => Error::Invalid {
                name,
                message: format!("{context}: {message}"),
            },
            other => other,
        }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
    pub fn invalid(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            name: name.into(),
            message: message.into(),
        }
    }
    pub fn mesh(source_name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Mesh {
            source_name: source_name.into(),
            message: message.into(),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn context_is_put_inside_the_message_not_around_it() {
        let e = Error::Solve("the anchor forces are not finite".into()).context("at t = 1 s");
        assert_eq!(
            e.to_string(),
            "solve failed: at t = 1 s: the anchor forces are not finite"
        );
        let g = Error::Gpu("the GPU device is lost".into()).context("at t = 1 s");
        assert_eq!(
            g.to_string(),
            "GPU failure: at t = 1 s: the GPU device is lost"
        );
        let io = Error::io("f.csv", std::io::Error::other("disk full")).context("at t = 1 s");
        assert_eq!(io.to_string(), "f.csv: disk full");
    }
}
