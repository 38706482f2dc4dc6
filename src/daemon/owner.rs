//! Who owns a claimed job, and whether that daemon is still alive.
//!
//! A daemon that claims `cur/<id>/` records itself in
//! `cur/<id>/.pixtween/owner.json`: its pid, a token unique to this run of
//! the daemon, the process start time the kernel reports (so a recycled pid
//! is not mistaken for the owner) and the names the job folder held when it
//! was claimed (so an interrupted job can be put back exactly as it came).
//! A daemon whose owner is dead re-queues the job.

use std::path::Path;
use std::time::SystemTime;

use serde::{Deserialize, Serialize};

use super::layout;

/// `cur/<id>/.pixtween/owner.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct Owner {
    pub pid: u32,
    pub token: String,
    #[serde(default)]
    pub proc_start: Option<u64>,
    pub claimed: String,
    /// The job folder's top-level names at claim time, sorted.
    pub files: Vec<String>,
}

/// This daemon process as an owner.
#[derive(Clone, Debug)]
pub struct Me {
    pub pid: u32,
    pub token: String,
    pub proc_start: Option<u64>,
}

impl Me {
    pub fn current() -> Self {
        let pid = std::process::id();
        let token = format!("{pid}-{}", layout::unix_ms(SystemTime::now()));
        Me {
            pid,
            token,
            proc_start: proc_start_time(pid),
        }
    }

    pub fn owner(&self, files: Vec<String>) -> Owner {
        Owner {
            pid: self.pid,
            token: self.token.clone(),
            proc_start: self.proc_start,
            claimed: layout::rfc3339(SystemTime::now()),
            files,
        }
    }
}

/// Field 22 (`starttime`) of `/proc/<pid>/stat`, or `None` when the process
/// does not exist, is a zombie, or there is no `/proc`.
pub fn proc_start_time(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces.
    let rest = &text[text.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    if fields.first() == Some(&"Z") || fields.first() == Some(&"X") {
        return None;
    }
    fields.get(19)?.parse().ok()
}

/// Is the daemon that wrote `owner` still running? Where there is no
/// `/proc`, a foreign owner is assumed alive (never steal a running job).
pub fn is_alive(owner: &Owner, me: &Me) -> bool {
    if owner.token == me.token {
        return true;
    }
    if owner.pid == me.pid {
        return false; // our pid, an earlier run: that daemon is gone
    }
    if !Path::new("/proc/self/stat").exists() {
        return true;
    }
    match proc_start_time(owner.pid) {
        None => false,
        Some(start) => owner.proc_start.is_none_or(|s| s == start),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn liveness() {
        let me = Me::current();
        assert!(is_alive(&me.owner(vec![]), &me));
        let mut earlier = me.owner(vec![]);
        earlier.token = "old".into();
        assert!(
            !is_alive(&earlier, &me),
            "same pid, other token: a previous run"
        );
        if Path::new("/proc/self/stat").exists() {
            let mut child = std::process::Command::new("true").spawn().unwrap();
            let pid = child.id();
            child.wait().unwrap();
            let dead = Owner {
                pid,
                token: "x".into(),
                proc_start: None,
                claimed: String::new(),
                files: vec![],
            };
            assert!(!is_alive(&dead, &me));
            // pid 1 is alive; a wrong start time means a recycled pid.
            let init = Owner {
                pid: 1,
                token: "y".into(),
                proc_start: proc_start_time(1),
                claimed: String::new(),
                files: vec![],
            };
            assert!(is_alive(&init, &me));
            let recycled = Owner {
                proc_start: proc_start_time(1).map(|s| s + 1),
                ..init
            };
            assert!(!is_alive(&recycled, &me));
        }
    }
}
