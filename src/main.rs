//! The swimnet command line. Parsing and error rendering only; the work is in the library.

mod cli;

use clap::Parser;

fn main() {
    // Mesa's software Vulkan driver (which wgpu may enumerate while looking for a GPU) prints
    // an error when XDG_RUNTIME_DIR is unset; give it a private folder, before any thread
    // starts, so that CPU-only machines see no spurious message.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join("swimnet-xdg");
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
    let cli = cli::Cli::parse();
    if let Err(e) = cli::run(cli) {
        eprintln!("error: {e}");
        let mut src = std::error::Error::source(&e);
        while let Some(s) = src {
            eprintln!("  caused by: {s}");
            src = s.source();
        }
        std::process::exit(1);
    }
}
