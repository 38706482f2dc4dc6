//! Who owns a claimed job, and whether that daemon is still alive.
//!
//! A daemon that claims `cur/<id>/` records itself in
//! `cur/<id>/.pixtween/owner.json`: its pid, a token unique to this run of
//! the daemon, the process start time the kernel reports (so a recycled pid
//! is not mistaken for the owner), the names the job folder held when it
//! was claimed (so an interrupted job can be put back exactly as it came),
//! and the *pid realm* it runs in: its host name, machine id
//! (`/etc/machine-id`, else the boot id), boot id and PID namespace. A pid
//! means something only inside its realm: a daemon judges an owner of its
//! own realm by pid and start time, as a process table can answer at once.
//!
//! An owner of another realm (another machine on a shared folder, or a
//! container with its own PID namespace) is judged by its *lease* only: the
//! owner rewrites `cur/<id>/.pixtween/lease` every renew period while the
//! job runs (a counter and its clock, [`Lease`]). Another daemon remembers,
//! on its own monotonic clock, when it last saw the lease change, and
//! takes the job over once it has not changed for [`LEASE_PERIODS`] renew
//! periods (the owner's period, written in the lease). The two machines'
//! clocks are never compared, so clock skew cannot expire a lease early;
//! the bound of ten periods (10 s by default) rides out a stalled writer
//! (a paused process, a slow disk, an NFS server hiccup: nine renewals in
//! a row may be lost) and NFS attribute caching, which makes a change
//! visible to other clients only after a few seconds at worst when files
//! are re-opened (close-to-open consistency). This is the lease scheme of
//! Gray and Cheriton (1989) with the clock-skew term removed by measuring
//! expiry on the reader's clock alone.

use std::path::Path;
use std::time::{Duration, SystemTime};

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
    /// The owner's host name (for people reading the record).
    #[serde(default)]
    pub host: Option<String>,
    /// The owner's pid realm ([`realm`]); a record without one (an older
    /// daemon) is taken to be of this realm.
    #[serde(default)]
    pub realm: Option<String>,
    /// The owner's lease renew period in milliseconds.
    #[serde(default)]
    pub renew_ms: Option<u64>,
}

/// A lease is expired after this many of its renew periods without a
/// change (see the module doc).
pub const LEASE_PERIODS: u32 = 10;

/// The default lease renew period.
pub const RENEW: Duration = Duration::from_secs(1);

/// `cur/<id>/.pixtween/lease`: what the owner rewrites every period.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct Lease {
    pub token: String,
    /// Renewals so far (the reader watches this change).
    pub seq: u64,
    /// The owner's clock at the renewal (for people; never compared).
    pub renewed: String,
    pub renew_ms: u64,
}

/// The environment variable that fakes this process's pid realm (tests:
/// two daemons "on different machines" on one host).
pub const MACHINE_ENV: &str = "PIXTWEEN_TEST_MACHINE_ID";

fn read_trimmed(path: &str) -> Option<String> {
    let s = std::fs::read_to_string(path).ok()?;
    let s = s.trim();
    (!s.is_empty()).then(|| s.to_string())
}

/// This host's name (`/proc/sys/kernel/hostname`, else `/etc/hostname`).
pub fn host_name() -> String {
    read_trimmed("/proc/sys/kernel/hostname")
        .or_else(|| read_trimmed("/etc/hostname"))
        .unwrap_or_else(|| "unknown".to_string())
}

/// Where a pid means something: `machine/boot/pidns`, from
/// `/etc/machine-id` (else the boot id), `/proc/sys/kernel/random/boot_id`
/// and the inode of `/proc/self/ns/pid`. Two processes with the same realm
/// see the same process table. [`MACHINE_ENV`] replaces it (tests).
pub fn realm() -> String {
    if let Some(fake) = std::env::var(MACHINE_ENV).ok().filter(|v| !v.is_empty()) {
        return format!("test:{fake}");
    }
    let boot = read_trimmed("/proc/sys/kernel/random/boot_id").unwrap_or_default();
    let machine = read_trimmed("/etc/machine-id").unwrap_or_else(|| boot.clone());
    let ns = std::fs::read_link("/proc/self/ns/pid")
        .map(|p| p.to_string_lossy().into_owned())
        .unwrap_or_default();
    format!("{machine}/{boot}/{ns}")
}

/// This daemon process as an owner.
#[derive(Clone, Debug)]
pub struct Me {
    pub pid: u32,
    pub token: String,
    pub proc_start: Option<u64>,
    pub host: String,
    pub realm: String,
    pub renew: Duration,
}

/// A short tag of a realm for tokens (FNV-1a, 32 bits, hex).
pub fn realm_tag(realm: &str) -> String {
    let mut h: u32 = 0x811c_9dc5;
    for b in realm.bytes() {
        h = (h ^ u32::from(b)).wrapping_mul(0x0100_0193);
    }
    format!("{h:08x}")
}

impl Me {
    pub fn current() -> Self {
        Me::with_renew(RENEW)
    }

    /// This process, renewing its leases every `renew`.
    pub fn with_renew(renew: Duration) -> Self {
        let pid = std::process::id();
        let realm = realm();
        let token = format!(
            "{pid}-{}-{}",
            layout::unix_ms(SystemTime::now()),
            realm_tag(&realm)
        );
        Me {
            pid,
            token,
            proc_start: proc_start_time(pid),
            host: host_name(),
            realm,
            renew,
        }
    }

    /// Is a record of `realm` (none: an older daemon's) judged by pid?
    pub fn same_realm(&self, realm: Option<&str>) -> bool {
        realm.is_none_or(|r| r == self.realm)
    }

    /// The lease for renewal `seq`.
    pub fn lease(&self, seq: u64) -> Lease {
        Lease {
            token: self.token.clone(),
            seq,
            renewed: layout::rfc3339(SystemTime::now()),
            renew_ms: self.renew.as_millis() as u64,
        }
    }

    pub fn owner(&self, files: Vec<String>) -> Owner {
        Owner {
            pid: self.pid,
            token: self.token.clone(),
            proc_start: self.proc_start,
            claimed: layout::rfc3339(SystemTime::now()),
            files,
            host: Some(self.host.clone()),
            realm: Some(self.realm.clone()),
            renew_ms: Some(self.renew.as_millis() as u64),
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

/// Is the daemon that wrote `owner`, a daemon of this realm, still
/// running? Where there is no `/proc`, a foreign owner is assumed alive
/// (never steal a running job). Owners of other realms are judged by their
/// lease ([`Me::same_realm`]; the server tracks leases).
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
                host: None,
                realm: None,
                renew_ms: None,
            };
            assert!(!is_alive(&dead, &me));
            // pid 1 is alive; a wrong start time means a recycled pid.
            let init = Owner {
                pid: 1,
                token: "y".into(),
                proc_start: proc_start_time(1),
                claimed: String::new(),
                files: vec![],
                host: None,
                realm: None,
                renew_ms: None,
            };
            assert!(is_alive(&init, &me));
            let recycled = Owner {
                proc_start: proc_start_time(1).map(|s| s + 1),
                ..init
            };
            assert!(!is_alive(&recycled, &me));
        }
    }

    #[test]
    fn realms() {
        let me = Me::current();
        assert!(me.same_realm(None), "an older record is of this realm");
        assert!(me.same_realm(Some(&me.realm)));
        assert!(!me.same_realm(Some("another/machine/pid:[1]")));
        assert!(me.token.ends_with(&realm_tag(&me.realm)));
        let o = me.owner(vec!["job.json".into()]);
        let back: Owner = serde_json::from_str(&serde_json::to_string(&o).unwrap()).unwrap();
        assert_eq!(back, o);
        // An older daemon's record (no realm, no lease) still reads.
        let old: Owner =
            serde_json::from_str(r#"{"pid": 7, "token": "7-1", "claimed": "", "files": []}"#)
                .unwrap();
        assert_eq!((old.realm, old.renew_ms), (None, None));
    }
}
