//! Driving mspdebug's simulator conversationally, and parsing what it prints.

use std::io::{Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

const PROMPT: &str = "(mspdebug) ";

/// One `mspdebug -q sim` process. Commands go to its stdin one at a time; the answer
/// is everything it prints up to the next prompt.
pub struct Sim {
    child: Child,
    stdin: ChildStdin,
    rx: Receiver<Vec<u8>>,
    pending: String,
    timeout: Duration,
    /// Everything sent and received, for the log file.
    pub transcript: String,
}

impl Sim {
    /// Starts the simulator and waits for its first prompt.
    pub fn start(timeout: Duration) -> Result<Sim, String> {
        let mut child = Command::new("mspdebug")
            .args(["-q", "sim"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start mspdebug ({e}); run verify/pil/install-tools.sh"))?;
        let stdin = child.stdin.take().unwrap();
        let (tx, rx) = channel();
        for mut stream in [
            Box::new(child.stdout.take().unwrap()) as Box<dyn Read + Send>,
            Box::new(child.stderr.take().unwrap()),
        ] {
            let tx = tx.clone();
            std::thread::spawn(move || {
                let mut buf = [0u8; 65536];
                loop {
                    match stream.read(&mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(n) => {
                            if tx.send(buf[..n].to_vec()).is_err() {
                                break;
                            }
                        }
                    }
                }
            });
        }
        let mut sim = Sim {
            child,
            stdin,
            rx,
            pending: String::new(),
            timeout,
            transcript: String::new(),
        };
        sim.read_to_prompt()?;
        Ok(sim)
    }

    fn read_to_prompt(&mut self) -> Result<String, String> {
        let deadline = Instant::now() + self.timeout;
        loop {
            if let Some(pos) = self.pending.find(PROMPT) {
                let out = self.pending[..pos].to_string();
                self.pending.drain(..pos + PROMPT.len());
                self.transcript.push_str(&out);
                return Ok(out);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(bytes) => self.pending.push_str(&String::from_utf8_lossy(&bytes)),
                Err(RecvTimeoutError::Timeout) => {
                    return Err(format!(
                        "mspdebug gave no prompt within {:?} (firmware stuck?); last output: {:?}",
                        self.timeout,
                        tail(&self.pending, 400)
                    ));
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(format!(
                        "mspdebug exited; last output: {:?}",
                        tail(&self.pending, 400)
                    ));
                }
            }
        }
    }

    /// Sends one command and returns what mspdebug printed for it (its echo of the
    /// command line included).
    pub fn cmd(&mut self, line: &str) -> Result<String, String> {
        self.transcript.push_str(PROMPT);
        writeln!(self.stdin, "{line}").map_err(|e| format!("writing to mspdebug: {e}"))?;
        self.stdin
            .flush()
            .map_err(|e| format!("writing to mspdebug: {e}"))?;
        self.read_to_prompt()
    }

    /// Like [`Sim::cmd`], failing on mspdebug's error messages.
    pub fn cmd_ok(&mut self, line: &str) -> Result<String, String> {
        let out = self.cmd(line)?;
        let lower = out.to_lowercase();
        if lower.contains("error") || lower.contains("unknown command") || lower.contains("can't") {
            return Err(format!("mspdebug command {line:?} failed: {out}"));
        }
        Ok(out)
    }

    /// Loads an ELF image.
    pub fn prog(&mut self, elf: &Path) -> Result<(), String> {
        let out = self.cmd_ok(&format!("prog {}", elf.display()))?;
        if !out.contains("Done") {
            return Err(format!("prog failed: {out}"));
        }
        Ok(())
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = writeln!(self.stdin, "exit");
        let _ = self.stdin.flush();
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn tail(s: &str, n: usize) -> &str {
    let mut start = s.len().saturating_sub(n);
    while !s.is_char_boundary(start) {
        start += 1;
    }
    &s[start..]
}

/// The value of register `name` ("PC", "R12", ...) in the register dump that `run`
/// prints when it stops: `( PC: 0497e)`, `(R12: 00001)`.
pub fn parse_reg(out: &str, name: &str) -> Option<u32> {
    let key = format!("{name}: ");
    let mut rest = out;
    while let Some(p) = rest.find(&key) {
        let before = &rest[..p];
        let after = &rest[p + key.len()..];
        // The register name must be preceded by '(' and optional spaces.
        if before.trim_end_matches(' ').ends_with('(') {
            let hex: String = after
                .chars()
                .take_while(|c| c.is_ascii_hexdigit())
                .collect();
            return u32::from_str_radix(&hex, 16).ok();
        }
        rest = after;
    }
    None
}

/// Counters printed by `simio info tr` (mspdebug's tracer).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Trace {
    /// "Instruction count": instructions executed since the last `simio config tr clear`.
    pub instructions: u64,
    /// "MCLK": CPU clock cycles over the same interval.
    pub mclk: u64,
}

/// Parses the output of `simio info tr`.
pub fn parse_trace(out: &str) -> Option<Trace> {
    let field = |label: &str| -> Option<u64> {
        let line = out.lines().find(|l| l.trim_start().starts_with(label))?;
        line[line.find(label)? + label.len()..]
            .trim()
            .trim_start_matches(':')
            .trim()
            .parse()
            .ok()
    };
    Some(Trace {
        instructions: field("Instruction count")?,
        mclk: field("MCLK")?,
    })
}

/// Parses the hex dump printed by `md ADDR LEN` (`    00200: 19 91 01 00 ... |....|`)
/// into bytes, checking that it starts at `addr` and is contiguous.
pub fn parse_md(out: &str, addr: u32) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    for line in out.lines() {
        let line = line.trim();
        let Some((a, rest)) = line.split_once(": ") else {
            continue;
        };
        let Ok(a) = u32::from_str_radix(a, 16) else {
            continue;
        };
        if a != addr + bytes.len() as u32 {
            return Err(format!("md: unexpected line address {a:#x} in {line:?}"));
        }
        let hex = rest.split('|').next().unwrap_or("");
        for b in hex.split_whitespace() {
            bytes.push(u8::from_str_radix(b, 16).map_err(|e| format!("md: {e} in {line:?}"))?);
        }
    }
    Ok(bytes)
}

/// Little-endian 16-bit words.
pub fn words(bytes: &[u8]) -> Vec<u16> {
    bytes
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const STOP: &str = "run\nRunning. Press Ctrl+C to interrupt...\n    ( PC: 0497e)  ( R4: 00000)  ( R8: 0021c)  (R12: 01003)  \n    ( SP: 021e8)  ( R5: 00000)  ( R9: 00000)  (R13: 021e8)  \npil_mark:\n    0497e: 82 4c 9c 04   MOV R12, &LAST\n";

    #[test]
    fn registers() {
        assert_eq!(parse_reg(STOP, "PC"), Some(0x497e));
        assert_eq!(parse_reg(STOP, "R12"), Some(0x1003));
        assert_eq!(parse_reg(STOP, "R2"), None);
        assert_eq!(parse_reg(STOP, "SP"), Some(0x21e8));
    }

    #[test]
    fn trace() {
        let out = "simio info tr\nInstruction count: 20452\nMCLK:              49099\nSMCLK              49099\nACLK:              191\nNo IRQ is pending\n";
        assert_eq!(
            parse_trace(out),
            Some(Trace {
                instructions: 20452,
                mclk: 49099
            })
        );
        assert_eq!(parse_trace("nothing"), None);
    }

    #[test]
    fn memory_dump() {
        let out = "md PIL_INFO 20\n    00200: 19 91 01 00 05 00 40 00 00 00 00 00 00 00 00 00 |......@.........|\n    00210: ff 7f 00 80             |....    |\n";
        let b = parse_md(out, 0x200).unwrap();
        assert_eq!(b.len(), 20);
        assert_eq!(words(&b)[..3], [0x9119, 1, 5]);
        assert_eq!(words(&b)[8..], [0x7fff, 0x8000]);
        assert!(parse_md(out, 0x202).is_err());
    }
}
