//! Symbols and section sizes of the firmware ELF, through the nightly toolchain's
//! `llvm-nm` and `llvm-size` (component `llvm-tools`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Paths of the LLVM tools shipped with a rustup toolchain.
pub struct LlvmTools {
    pub nm: PathBuf,
    pub size: PathBuf,
}

impl LlvmTools {
    /// Finds the tools in `<sysroot>/lib/rustlib/<host>/bin`.
    pub fn find(toolchain: &str) -> Result<LlvmTools, String> {
        let out = Command::new("rustc")
            .args([format!("+{toolchain}").as_str(), "--print", "sysroot"])
            .env_remove("RUSTUP_TOOLCHAIN")
            .output()
            .map_err(|e| format!("cannot run rustc +{toolchain}: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "rustc +{toolchain} --print sysroot failed: {}",
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        let sysroot = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
        let vv = Command::new("rustc")
            .args([format!("+{toolchain}").as_str(), "-vV"])
            .env_remove("RUSTUP_TOOLCHAIN")
            .output()
            .map_err(|e| e.to_string())?;
        let host = String::from_utf8_lossy(&vv.stdout)
            .lines()
            .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
            .ok_or("rustc -vV printed no host")?;
        let bin = sysroot.join("lib/rustlib").join(host).join("bin");
        let tools = LlvmTools {
            nm: bin.join("llvm-nm"),
            size: bin.join("llvm-size"),
        };
        for t in [&tools.nm, &tools.size] {
            if !t.exists() {
                return Err(format!(
                    "{} missing: run verify/pil/install-tools.sh (llvm-tools)",
                    t.display()
                ));
            }
        }
        Ok(tools)
    }
}

/// One symbol from `llvm-nm`.
#[derive(Clone, Debug)]
pub struct Symbol {
    pub addr: u32,
    pub size: u32,
    pub kind: char,
}

/// All defined symbols, by demangled name. Symbols from assembly carry no size; they
/// get the distance to the next text symbol.
pub fn symbols(tools: &LlvmTools, elf: &Path) -> Result<BTreeMap<String, Symbol>, String> {
    let out = Command::new(&tools.nm)
        .args(["-n", "-S", "-C", "--defined-only"])
        .arg(elf)
        .output()
        .map_err(|e| format!("llvm-nm: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "llvm-nm failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    parse_nm(&String::from_utf8_lossy(&out.stdout))
}

fn parse_nm(text: &str) -> Result<BTreeMap<String, Symbol>, String> {
    let mut list: Vec<(String, Symbol)> = Vec::new();
    for line in text.lines() {
        let f: Vec<&str> = line.splitn(4, ' ').collect();
        let (addr, size, kind, name) = match f.len() {
            4 if f[2].len() == 1 => (f[0], f[1], f[2], f[3]),
            _ => {
                // No size column: "addr kind name".
                let f: Vec<&str> = line.splitn(3, ' ').collect();
                if f.len() != 3 || f[1].len() != 1 {
                    continue;
                }
                (f[0], "0", f[1], f[2])
            }
        };
        let (Ok(addr), Ok(size)) = (u32::from_str_radix(addr, 16), u32::from_str_radix(size, 16))
        else {
            continue;
        };
        list.push((
            name.to_string(),
            Symbol {
                addr,
                size,
                kind: kind.chars().next().unwrap(),
            },
        ));
    }
    let text_addrs: Vec<u32> = list
        .iter()
        .filter(|(_, s)| s.kind.eq_ignore_ascii_case(&'t'))
        .map(|(_, s)| s.addr)
        .collect();
    for (_, s) in list.iter_mut() {
        if s.size == 0
            && s.kind.eq_ignore_ascii_case(&'t')
            && let Some(&next) = text_addrs.iter().find(|&&a| a > s.addr)
        {
            s.size = next - s.addr;
        }
    }
    Ok(list.into_iter().collect())
}

/// Section sizes from `llvm-size -A`.
pub fn sections(tools: &LlvmTools, elf: &Path) -> Result<BTreeMap<String, u32>, String> {
    let out = Command::new(&tools.size)
        .arg("-A")
        .arg(elf)
        .output()
        .map_err(|e| format!("llvm-size: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "llvm-size failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let mut m = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() == 3
            && f[0].starts_with('.')
            && let Ok(sz) = f[1].parse()
        {
            m.insert(f[0].to_string(), sz);
        }
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nm_lines() {
        let t = "00004000 T _start\n0000403a T __mspabi_slll\n00004048 0000000e t foo::bar<u32 as x>::baz\n00000200 00000010 B PIL_INFO\n";
        let m = parse_nm(t).unwrap();
        assert_eq!(m["_start"].size, 0x3a);
        assert_eq!(m["__mspabi_slll"].size, 0xe);
        assert_eq!(m["foo::bar<u32 as x>::baz"].size, 0xe);
        assert_eq!(m["PIL_INFO"].addr, 0x200);
    }
}
