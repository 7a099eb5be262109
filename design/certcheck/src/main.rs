//! `twsbr-certcheck DIR|FILE...`: re-checks twsbr's certificate files independently.
//!
//! Exit 0 when every file is accepted, 1 when one is rejected (each rejection names the
//! failing condition and pivot), 2 for input that cannot be checked (unreadable, malformed,
//! or no certificate file at all).

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let arguments: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    if arguments.is_empty() {
        eprintln!("usage: twsbr-certcheck DIR|FILE...");
        return ExitCode::from(2);
    }
    let mut files = Vec::new();
    for argument in &arguments {
        if argument.is_dir() {
            match certcheck::certificate_files(argument) {
                Ok(found) => files.extend(found),
                Err(error) => {
                    eprintln!("error: {error}");
                    return ExitCode::from(2);
                }
            }
        } else {
            files.push(argument.clone());
        }
    }
    if files.is_empty() {
        eprintln!("error: no certificate file (*.json) found");
        return ExitCode::from(2);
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
                return ExitCode::from(2);
            }
        }
    }
    println!("{} accepted, {rejected} rejected", files.len() - rejected);
    if rejected == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
