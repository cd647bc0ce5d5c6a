//! `checkpoint_index DIR`: prints the index of the checkpoints in `DIR` that
//! the page fetches (`dist/checkpoints/index.json`, written by
//! `web/build.sh`), with the rules of `tjunction_web::shipped`.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(dir) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: checkpoint_index DIR");
        return ExitCode::from(2);
    };
    match tjunction_web::shipped::index_of_dir(&dir) {
        Ok(index) => {
            println!("{index}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
