//! Room for recordings: the free space of the file system a path is on, so that a study can
//! decline a run whose recording would not fit instead of failing it hours in.

use std::path::Path;

/// Bytes available to an unprivileged writer on the file system holding `path` (None where
/// the platform or the call cannot say).
#[cfg(unix)]
pub fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    // SAFETY: `c` is a valid NUL-terminated path and `st` a writable statvfs the call fills.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some(st.f_bavail as u64 * st.f_frsize as u64)
}

#[cfg(not(unix))]
pub fn free_bytes(_path: &Path) -> Option<u64> {
    None
}

/// `bytes` for a message: kB, MB or GB with three significant digits.
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.3} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.3} MB", b / 1e6)
    } else {
        format!("{:.1} kB", b / 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The free space of the working directory's file system is what `df` reports for it, to
    /// the churn of a busy disk between the two readings (1 %).
    #[test]
    fn free_bytes_agrees_with_df() {
        let ours = free_bytes(Path::new(".")).expect("statvfs of the working directory");
        let out = std::process::Command::new("df")
            .args(["-B1", "--output=avail", "."])
            .output()
            .expect("running df");
        let text = String::from_utf8_lossy(&out.stdout);
        let df: u64 = text
            .lines()
            .nth(1)
            .and_then(|l| l.trim().parse().ok())
            .expect("df's available bytes");
        let diff = ours.abs_diff(df) as f64;
        assert!(diff <= 0.01 * df as f64, "statvfs {ours} against df {df}");
    }
}
