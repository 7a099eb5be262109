//! `twsbr check-certificates DIR`: the independent checker (`certcheck`) on the files that
//! `twsbr design --certificates DIR` wrote.

use std::path::Path;

use super::Outcome;

/// Runs the checker on every `*.json` of `directory`: exit 0 when all are accepted, 1 when
/// one is rejected, 2 when a file cannot be checked or there is none.
pub fn run(directory: &Path) -> Outcome {
    let files = match certcheck::certificate_files(directory) {
        Ok(files) => files,
        Err(error) => {
            eprintln!("error: {error}");
            return Outcome::InvalidInput;
        }
    };
    if files.is_empty() {
        eprintln!(
            "error: {}: no certificate file (*.json)",
            directory.display()
        );
        return Outcome::InvalidInput;
    }
    let mut rejected = 0;
    for file in &files {
        match certcheck::check_file(file) {
            Ok(verdict) => {
                print!("{}", verdict.render(&file.display().to_string()));
                if !verdict.accepted() {
                    rejected += 1;
                }
            }
            Err(error) => {
                eprintln!("{error}");
                return Outcome::InvalidInput;
            }
        }
    }
    println!("{} accepted, {rejected} rejected", files.len() - rejected);
    if rejected == 0 {
        Outcome::Success
    } else {
        Outcome::Failed
    }
}
