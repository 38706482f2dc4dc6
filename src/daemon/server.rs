//! The daemon: watch `new/`, claim jobs by rename, run them on worker
//! threads, publish to `done/` or `failed/`, recover jobs of dead daemons.
//!
//! Threads: one dispatcher (this module's [`Daemon::run`]; it owns the
//! notify watcher, the [`Debouncer`] and the periodic rescan), `--jobs N`
//! workers taking ids from one FIFO queue (arrival order), and a heartbeat
//! that rewrites `daemon.json` every second. A worker claims a job only when
//! it is free to run it, so several daemons on one ROOT share the load and
//! `rename(new/<id>, cur/<id>)` decides who runs it. Anything a job does —
//! an error, a panic in the engine — ends that job in `failed/`; the daemon
//! lives on. Its `error.json` ([`error_json`]) tells the request's faults
//! from the machine's (kind `io`: a full disk, an unusable folder of ROOT,
//! with `retry` when the cause may pass). At start the daemon creates ROOT
//! private (0700, see [`Layout::create`]) and warns once, on one stderr
//! line, when an existing ROOT or one of its folders is writable by group
//! or others. On stop (SIGTERM / Ctrl-C) running jobs are asked to cancel
//! through the progress callback and put back into `new/` unless they
//! finish first.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fs;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex};
use std::thread;
use std::time::{Duration, Instant, SystemTime};

use notify::{EventKind, RecursiveMode, Watcher};
use serde_json::{Value, json};

use super::debounce::Debouncer;
use super::job::{self, PRIVATE_DIR, Prepared};
use super::layout::{self, Layout};
use super::owner::{self, Me, Owner};
use crate::error::{Error, ErrorKind, Result};
use crate::pipeline::{self, Progress, ProgressReport, RunSummary};
use crate::protocol::Limits;
use crate::protocol::sealed::{Files, Folder};

/// Runs one `pixtween/1` request into `out_dir` (which must not exist and
/// must appear complete by one rename). The daemon uses the real pipeline;
/// tests inject fakes.
pub trait Runner: Send + Sync {
    fn run(&self, request: &Path, out_dir: &Path, progress: Progress<'_>) -> Result<RunSummary>;

    /// Runs a claimed job whose files are all opened beneath `job.folder`
    /// and whose output is written into `job.out_parent` as
    /// `job.out_name` ([`crate::protocol::sealed`]). The default runs
    /// [`Runner::run`] by path (for fakes in tests).
    fn run_sealed(&self, job: &SealedJob<'_>, progress: Progress<'_>) -> Result<RunSummary> {
        self.run(
            job.request,
            &job.out_parent.path().join(job.out_name),
            progress,
        )
    }
}

/// A claimed job as [`Runner::run_sealed`] sees it.
#[derive(Debug)]
pub struct SealedJob<'a> {
    /// The request file, under `folder`'s path.
    pub request: &'a Path,
    /// The job folder: every name the request holds is opened beneath it.
    pub folder: &'a Folder,
    /// The daemon's private folder inside the job, and the name of the
    /// output folder to create in it.
    pub out_parent: &'a Folder,
    pub out_name: &'a str,
}

/// The engine: [`pipeline::run_request_file_limited`] within `limits`.
#[derive(Clone, Copy, Debug, Default)]
pub struct PipelineRunner {
    pub limits: Limits,
}

impl Runner for PipelineRunner {
    fn run(&self, request: &Path, out_dir: &Path, progress: Progress<'_>) -> Result<RunSummary> {
        pipeline::run_request_file_limited(request, out_dir, None, &self.limits, progress)
    }

    fn run_sealed(&self, job: &SealedJob<'_>, progress: Progress<'_>) -> Result<RunSummary> {
        pipeline::run_request_in(
            Files::Sealed(job.folder),
            job.request,
            pipeline::Out::In(job.out_parent, job.out_name),
            None,
            &self.limits,
            progress,
        )
    }
}

/// Daemon settings.
#[derive(Clone, Debug)]
pub struct Config {
    pub root: PathBuf,
    /// Jobs run at once (worker threads), at least 1.
    pub jobs: usize,
    pub verbose: bool,
    /// Fallback rescan period for lost notify events.
    pub rescan: Duration,
    /// Limits the daemon checks before a job runs (folder size, paths,
    /// JSON and sheet sizes); the runner gets its own copy.
    pub limits: Limits,
    /// How long a job in `cur/` without an owner record waits before it is
    /// re-queued (default [`ORPHAN_GRACE`]).
    pub orphan_grace: Duration,
    /// How often the leases of running jobs are renewed (default
    /// [`owner::RENEW`]); another machine's daemon takes a job over after
    /// [`owner::LEASE_PERIODS`] periods without a renewal.
    pub lease_renew: Duration,
}

impl Config {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        let jobs = thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        Config {
            root: root.into(),
            jobs,
            verbose: false,
            rescan: Duration::from_secs(2),
            limits: Limits::default(),
            orphan_grace: ORPHAN_GRACE,
            lease_renew: owner::RENEW,
        }
    }
}

/// A job in `cur/` with no `owner.json` is re-queued after this long (its
/// claimer died between the rename and writing the owner file, or while
/// publishing, after the owner record was removed). [`Config::orphan_grace`].
pub const ORPHAN_GRACE: Duration = Duration::from_secs(10);
const QUIET: Duration = Duration::from_millis(5);
const MAX_DELAY: Duration = Duration::from_millis(50);
const PROGRESS_EVERY: Duration = Duration::from_millis(100);

#[derive(Default)]
struct Queue {
    order: VecDeque<String>,
    set: BTreeSet<String>,
}

struct Shared {
    layout: Layout,
    runner: Arc<dyn Runner>,
    stop: Arc<AtomicBool>,
    me: Me,
    verbose: bool,
    queue: Mutex<Queue>,
    wake: Condvar,
    running: Mutex<BTreeSet<String>>,
    limits: Limits,
    orphan_grace: Duration,
    /// The private folders (`cur/<id>/.pixtween`) of the jobs this daemon
    /// runs, whose leases the heartbeat renews, with the renewal count.
    leases: Mutex<BTreeMap<String, (Folder, u64)>>,
    /// Leases of other realms' jobs as last seen: the text, and when (on
    /// this daemon's clock) it was first seen so.
    seen: Mutex<BTreeMap<String, (String, Instant)>>,
}

/// The lease file in a job's private folder.
const LEASE_FILE: &str = "lease";

/// The folder-watch daemon.
pub struct Daemon {
    cfg: Config,
    runner: Arc<dyn Runner>,
    stop: Arc<AtomicBool>,
}

impl std::fmt::Debug for Daemon {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Daemon")
            .field("cfg", &self.cfg)
            .finish_non_exhaustive()
    }
}

enum Key {
    New(String),
    Cancel(String),
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn exists(p: &Path) -> bool {
    fs::symlink_metadata(p).is_ok()
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Top-level names of a folder, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .filter_map(|e| e.file_name().into_string().ok())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Removes `p` (a folder with everything in it), through a handle on its
/// parent folder: nothing is followed, neither `p` nor its parent's name.
fn remove_any(p: &Path) {
    let (Some(parent), Some(name)) = (p.parent(), p.file_name().and_then(|n| n.to_str())) else {
        return;
    };
    if let Ok(f) = Folder::open(parent) {
        let _ = f.remove_tree(name);
    }
}

/// Removes every top-level entry of `dir` that is not in `keep` (what the
/// daemon added: results, progress, its private folder).
fn strip_to(dir: &Path, keep: &[String]) {
    if let Ok(f) = Folder::open(dir) {
        strip_folder(&f, keep);
    }
}

/// [`strip_to`] on an open folder.
fn strip_folder(f: &Folder, keep: &[String]) {
    for n in f.names().unwrap_or_default() {
        if !keep.contains(&n) {
            let _ = f.remove_tree(&n);
        }
    }
}

/// The content of `error.json` for `e`: `format`, `kind`, `message`,
/// `retry` (always present: `true` only for a transient machine failure,
/// see [`Error::retry`]) and `field` when one field is to blame. Paths
/// inside the job folder `dir` are shown relative to it (the folder moves
/// from `cur/` to `failed/`).
pub fn error_json(e: &Error, dir: &Path) -> Value {
    let mut prefix = dir.display().to_string();
    prefix.push(std::path::MAIN_SEPARATOR);
    let message = e.to_string().replace(&prefix, "");
    let mut v = json!({"format": "pixtween/1-error", "kind": e.kind().as_str(),
                       "message": message, "retry": e.retry()});
    if let Some(f) = e.field() {
        v["field"] = json!(f);
    }
    v
}

impl Daemon {
    pub fn new(cfg: Config, runner: Arc<dyn Runner>) -> Self {
        Daemon {
            cfg,
            runner,
            stop: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Setting this flag stops the daemon (running jobs finish or are
    /// re-queued); signal handlers set it.
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }

    /// Runs until the stop flag is set.
    pub fn run(self) -> Result<()> {
        let layout0 = Layout::new(&self.cfg.root);
        layout0.create()?;
        let root =
            fs::canonicalize(&self.cfg.root).map_err(|e| Error::output(&self.cfg.root, e))?;
        Layout::new(&root).check_real_dirs()?;
        let loose = Layout::new(&root).writable_by_others();
        if !loose.is_empty() {
            let list: Vec<String> = loose
                .iter()
                .map(|(d, mode)| {
                    let name = if *d == root {
                        "ROOT".to_string()
                    } else {
                        d.file_name()
                            .map_or_else(String::new, |n| format!("{}/", n.to_string_lossy()))
                    };
                    format!("{name} {mode:03o}")
                })
                .collect();
            eprintln!(
                "pixtween watch: warning: {} is writable by group or others ({}): other users can submit, cancel or alter jobs and results; make it private with `chmod -R go-rwx {}`",
                root.display(),
                list.join(", "),
                root.display()
            );
        }
        let shared = Arc::new(Shared {
            layout: Layout::new(root),
            runner: self.runner.clone(),
            stop: self.stop.clone(),
            me: Me::with_renew(self.cfg.lease_renew.max(Duration::from_millis(10))),
            verbose: self.cfg.verbose,
            queue: Mutex::new(Queue::default()),
            wake: Condvar::new(),
            running: Mutex::new(BTreeSet::new()),
            limits: self.cfg.limits,
            orphan_grace: self.cfg.orphan_grace,
            leases: Mutex::new(BTreeMap::new()),
            seen: Mutex::new(BTreeMap::new()),
        });
        let jobs = self.cfg.jobs.max(1);
        let started = SystemTime::now();

        let beat_stop = Arc::new(AtomicBool::new(false));
        let heartbeat = {
            let (s, stop) = (shared.clone(), beat_stop.clone());
            thread::Builder::new()
                .name("pixtween-heartbeat".into())
                .spawn(move || s.heartbeat(started, jobs, &stop))
                .map_err(|e| Error::Internal(format!("thread: {e}")))?
        };
        shared.write_daemon_json(started, jobs);

        let (tx, rx) = mpsc::channel::<notify::Result<notify::Event>>();
        let watcher = notify::recommended_watcher(move |res| {
            let _ = tx.send(res);
        })
        .and_then(|mut w| {
            w.watch(&shared.layout.new_dir(), RecursiveMode::NonRecursive)?;
            w.watch(&shared.layout.cancel(), RecursiveMode::NonRecursive)?;
            Ok(w)
        });
        let rescan_every = match &watcher {
            Ok(_) => self.cfg.rescan,
            Err(e) => {
                eprintln!("pixtween watch: file events unavailable ({e}); polling every 250 ms");
                Duration::from_millis(250).min(self.cfg.rescan)
            }
        };

        eprintln!(
            "pixtween watch: serving {} with {jobs} worker(s), pid {} on {} (leases renewed every {} ms)",
            shared.layout.root.display(),
            shared.me.pid,
            shared.me.host,
            shared.me.renew.as_millis()
        );
        shared.finish_stale_requeues();
        let mut orphans: BTreeMap<String, Instant> = BTreeMap::new();
        shared.rescan(&mut orphans);

        let mut workers = Vec::new();
        for i in 0..jobs {
            let s = shared.clone();
            let h = thread::Builder::new()
                .name(format!("pixtween-job-{i}"))
                .spawn(move || s.worker())
                .map_err(|e| Error::Internal(format!("thread: {e}")))?;
            workers.push(h);
        }

        let mut deb: Debouncer<(bool, String)> = Debouncer::new(QUIET, MAX_DELAY);
        let mut next_rescan = Instant::now() + rescan_every;
        while !shared.stop.load(Ordering::SeqCst) {
            let now = Instant::now();
            let mut wait = next_rescan
                .saturating_duration_since(now)
                .min(Duration::from_millis(100));
            if let Some(d) = deb.next_due() {
                wait = wait.min(d.saturating_duration_since(now));
            }
            match rx.recv_timeout(wait) {
                Ok(Ok(ev)) => {
                    if ev.need_rescan() {
                        shared.vlog(format_args!("event queue overflowed: rescanning"));
                        next_rescan = Instant::now();
                    }
                    if !matches!(ev.kind, EventKind::Remove(_) | EventKind::Access(_)) {
                        for p in &ev.paths {
                            if let Some(k) = shared.classify(p) {
                                deb.push(
                                    match k {
                                        Key::New(n) => (false, n),
                                        Key::Cancel(n) => (true, n),
                                    },
                                    Instant::now(),
                                );
                            }
                        }
                    }
                }
                Ok(Err(e)) => {
                    shared.vlog(format_args!("watch error ({e}): rescanning"));
                    next_rescan = Instant::now();
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    std::thread::sleep(wait);
                }
            }
            for (is_cancel, name) in deb.pop_ready(Instant::now()) {
                if is_cancel {
                    shared.on_cancel(&name);
                } else {
                    shared.offer(&name);
                }
            }
            if Instant::now() >= next_rescan {
                shared.rescan(&mut orphans);
                next_rescan = Instant::now() + rescan_every;
            }
        }

        drop(watcher);
        eprintln!("pixtween watch: stopping (running jobs finish or go back to new/)");
        shared.wake.notify_all();
        for w in workers {
            let _ = w.join();
        }
        beat_stop.store(true, Ordering::SeqCst);
        let _ = heartbeat.join();
        // Remove daemon.json only when it is ours (another daemon may share ROOT).
        let dj = shared.layout.daemon_json();
        if let Ok(text) = fs::read_to_string(&dj)
            && let Ok(v) = serde_json::from_str::<Value>(&text)
            && v.get("pid").and_then(Value::as_u64) == Some(u64::from(shared.me.pid))
        {
            let _ = fs::remove_file(&dj);
        }
        eprintln!("pixtween watch: stopped");
        Ok(())
    }
}

impl Shared {
    fn vlog(&self, args: std::fmt::Arguments<'_>) {
        if self.verbose {
            eprintln!("pixtween watch: {args}");
        }
    }

    fn write_daemon_json(&self, started: SystemTime, jobs: usize) {
        let now = SystemTime::now();
        let running = lock(&self.running).len();
        let v = json!({
            "format": "pixtween/1-daemon",
            "protocol": layout::PROTOCOL,
            "pid": self.me.pid,
            "version": env!("CARGO_PKG_VERSION"),
            "started": layout::rfc3339(started),
            "beat": layout::rfc3339(now),
            "beat_unix_ms": layout::unix_ms(now),
            "jobs": jobs,
            "running": running,
        });
        if let Err(e) = layout::write_json(&self.layout.daemon_json(), &v, false) {
            eprintln!("pixtween watch: cannot write daemon.json: {e}");
        }
    }

    fn heartbeat(&self, started: SystemTime, jobs: usize, stop: &AtomicBool) {
        let mut next = Instant::now() + Duration::from_secs(1);
        let mut next_lease = Instant::now() + self.me.renew;
        while !stop.load(Ordering::SeqCst) {
            thread::sleep(Duration::from_millis(50).min(self.me.renew / 4));
            if Instant::now() >= next_lease {
                self.renew_leases();
                next_lease = Instant::now() + self.me.renew;
            }
            if Instant::now() >= next {
                self.write_daemon_json(started, jobs);
                next += Duration::from_secs(1);
            }
        }
    }

    /// Writes the lease of a running job (renewal `seq`).
    fn write_lease(&self, private: &Folder, seq: u64) -> std::io::Result<()> {
        let text = serde_json::to_vec(&self.me.lease(seq)).unwrap_or_default();
        private.write_atomic(LEASE_FILE, &text, false)
    }

    /// Renews the lease of every job this daemon runs.
    fn renew_leases(&self) {
        let mut leases = lock(&self.leases);
        for (id, (private, seq)) in leases.iter_mut() {
            *seq += 1;
            if let Err(e) = self.write_lease(private, *seq) {
                eprintln!("pixtween watch: job {id}: cannot renew its lease: {e}");
            }
        }
    }

    fn classify(&self, p: &Path) -> Option<Key> {
        let name = p.file_name()?.to_str()?.to_string();
        let parent = p.parent()?;
        if parent == self.layout.new_dir() {
            Some(Key::New(name))
        } else if parent == self.layout.cancel() {
            Some(Key::Cancel(name))
        } else {
            None
        }
    }

    /// A name appeared in `new/`: queue it (or refuse an invalid id).
    fn offer(&self, name: &str) {
        if name.starts_with('.') {
            return; // temporary names are never jobs
        }
        let path = self.layout.new_dir().join(name);
        if !exists(&path) {
            return;
        }
        if !layout::valid_id(name) {
            let e = Error::request(
                Path::new(name),
                Some("id".to_string()),
                "job ids are 1 to 64 characters from A-Z a-z 0-9 _ -",
            );
            self.refuse(&path, name, &e);
            return;
        }
        let mut q = lock(&self.queue);
        if q.set.insert(name.to_string()) {
            q.order.push_back(name.to_string());
            drop(q);
            self.vlog(format_args!("{name}: queued"));
            self.wake.notify_one();
        }
    }

    fn on_cancel(&self, name: &str) {
        if layout::valid_id(name) && exists(&self.layout.new_dir().join(name)) {
            // Queued, not claimed yet: claim it now and fail it as cancelled.
            self.process(name);
        }
    }

    /// Startup and every few seconds: re-queue jobs of dead daemons, queue
    /// what is in `new/` (oldest first), act on pending cancels.
    fn rescan(&self, orphans: &mut BTreeMap<String, Instant>) {
        self.recover_cur(orphans);
        for name in layout::list_by_age(&self.layout.new_dir()) {
            self.offer(&name);
        }
        for name in names(&self.layout.cancel()) {
            if !layout::valid_id(&name) {
                continue;
            }
            if exists(&self.layout.new_dir().join(&name)) {
                self.on_cancel(&name);
            } else if exists(&self.layout.done().join(&name))
                || exists(&self.layout.failed().join(&name))
            {
                // The job is over: the cancel request is stale.
                let _ = fs::remove_file(self.layout.cancel().join(&name));
            }
        }
    }

    fn read_owner(dir: &Path) -> Option<Owner> {
        let text = fs::read_to_string(dir.join(PRIVATE_DIR).join("owner.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    fn recover_cur(&self, orphans: &mut BTreeMap<String, Instant>) {
        let cur = self.layout.cur();
        let listed = names(&cur);
        orphans.retain(|k, _| listed.contains(k));
        lock(&self.seen).retain(|k, _| listed.contains(k));
        for name in listed {
            if name.starts_with('.') || lock(&self.running).contains(&name) {
                continue;
            }
            let dir = cur.join(&name);
            match Self::read_owner(&dir) {
                Some(o) if !self.me.same_realm(o.realm.as_deref()) => {
                    if let Some(lease) = self.lease_expired(&name, &dir, &o) {
                        self.take_over(&name, Some(&o.files), &lease.1, Some(&lease.0));
                    }
                }
                Some(o) if owner::is_alive(&o, &self.me) => {}
                Some(o) => {
                    self.take_over(
                        &name,
                        Some(&o.files),
                        &format!("its daemon (pid {}) is gone", o.pid),
                        None,
                    );
                }
                None => {
                    let first = *orphans.entry(name.clone()).or_insert_with(Instant::now);
                    if first.elapsed() >= self.orphan_grace {
                        orphans.remove(&name);
                        self.take_over(&name, None, "it has no owner", None);
                    }
                }
            }
        }
    }

    /// The lease text of `dir` (empty when there is none).
    fn read_lease(dir: &Path) -> String {
        fs::read_to_string(dir.join(PRIVATE_DIR).join(LEASE_FILE)).unwrap_or_default()
    }

    /// For a job owned in another realm: `Some((lease text, why))` once its
    /// lease has not changed for [`owner::LEASE_PERIODS`] of the owner's
    /// renew periods, as measured on this daemon's clock since it first
    /// saw the lease so (see [`owner`]).
    fn lease_expired(&self, name: &str, dir: &Path, o: &Owner) -> Option<(String, String)> {
        let text = Self::read_lease(dir);
        let renew_ms = serde_json::from_str::<owner::Lease>(&text)
            .map(|l| l.renew_ms)
            .ok()
            .or(o.renew_ms)
            .unwrap_or(owner::RENEW.as_millis() as u64)
            .max(1);
        let bound = Duration::from_millis(renew_ms) * owner::LEASE_PERIODS;
        let mut seen = lock(&self.seen);
        let now = Instant::now();
        let entry = seen
            .entry(name.to_string())
            .or_insert_with(|| (text.clone(), now));
        if entry.0 != text {
            *entry = (text, now);
            return None;
        }
        let quiet = entry.1.elapsed();
        if quiet < bound {
            return None;
        }
        seen.remove(name);
        Some((
            text,
            format!(
                "its lease expired: the daemon pid {} on {} has not renewed it for {:.1} s (bound {:.1} s)",
                o.pid,
                o.host.as_deref().unwrap_or("another machine"),
                quiet.as_secs_f64(),
                bound.as_secs_f64()
            ),
        ))
    }

    /// Moves `cur/<name>` of a dead daemon back to `new/`, stripped of what
    /// that daemon added. The first rename makes one daemon the taker.
    /// `lease`: the expired lease of another realm's owner, checked again
    /// after the rename (a renewal since gives the job back).
    fn take_over(&self, name: &str, files: Option<&[String]>, why: &str, lease: Option<&str>) {
        let from = self.layout.cur().join(name);
        let stage = self
            .layout
            .cur()
            .join(format!(".requeue.{name}.{}", self.me.token));
        if fs::rename(&from, &stage).is_err() {
            return;
        }
        // Re-check inside our staging name: a live owner gets its job back.
        let alive = match (Self::read_owner(&stage), lease) {
            (Some(o), Some(text)) => {
                !self.me.same_realm(o.realm.as_deref()) && Self::read_lease(&stage) != text
            }
            (Some(o), None) => {
                self.me.same_realm(o.realm.as_deref()) && owner::is_alive(&o, &self.me)
            }
            (None, _) => false,
        };
        if alive {
            let _ = fs::rename(&stage, &from);
            return;
        }
        match files {
            Some(f) => strip_to(&stage, f),
            None => {
                // No owner record, so no list of the job's own files: remove
                // every name the daemon writes. A job holding such a name is
                // refused when claimed, so each was added by the daemon
                // (results moved in by a publish that was killed before its
                // final rename). Regression: tests/faults.rs
                // `regression_a_daemon_killed_while_publishing_leaves_a_job_that_reruns`.
                for n in names(&stage) {
                    if job::is_reserved(&n) {
                        remove_any(&stage.join(n));
                    }
                }
            }
        }
        self.finish_requeue(&stage, name, why);
    }

    fn finish_requeue(&self, stage: &Path, name: &str, why: &str) {
        let to = self.layout.new_dir().join(name);
        if exists(&to) || fs::rename(stage, &to).is_err() {
            let e = Error::Internal(format!(
                "job was interrupted ({why}) and could not be put back into new/"
            ));
            self.refuse(stage, name, &e);
            return;
        }
        eprintln!("pixtween watch: job {name}: re-queued ({why})");
        self.offer(name);
    }

    /// Staging folders of a re-queue interrupted by a crash.
    fn finish_stale_requeues(&self) {
        for n in names(&self.layout.cur()) {
            let Some(rest) = n.strip_prefix(".requeue.") else {
                continue;
            };
            let Some((id, token)) = rest.split_once('.') else {
                continue;
            };
            if token == self.me.token || !layout::valid_id(id) {
                continue;
            }
            let stage = self.layout.cur().join(&n);
            let mine = owner::realm_tag(&self.me.realm);
            if token.split('-').nth(2).is_some_and(|tag| tag != mine) {
                // Another realm's daemon: its pid means nothing here; leave
                // it a lease bound to finish.
                let age = fs::symlink_metadata(&stage)
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok())
                    .unwrap_or_default();
                if age < self.me.renew * owner::LEASE_PERIODS {
                    continue;
                }
            } else {
                let pid: Option<u32> = token.split('-').next().and_then(|p| p.parse().ok());
                if pid.is_some_and(|p| p != self.me.pid && owner::proc_start_time(p).is_some()) {
                    continue; // that daemon is still working on it
                }
            }
            remove_any(&stage.join(PRIVATE_DIR));
            remove_any(&stage.join("progress.json"));
            self.finish_requeue(&stage, id, "an earlier re-queue was interrupted");
        }
    }

    /// A free name in `failed/` for `name`: `name` itself when no terminal
    /// or (unless `own_cur`: it is ours) running folder has it, else
    /// `name.refused-<ms>`.
    fn failed_target(&self, name: &str, own_cur: bool) -> PathBuf {
        let taken = |n: &str| {
            exists(&self.layout.done().join(n))
                || exists(&self.layout.failed().join(n))
                || (!own_cur && exists(&self.layout.cur().join(n)))
        };
        if !taken(name) && !name.starts_with('.') {
            return self.layout.failed().join(name);
        }
        let short: String = name.chars().take(100).collect();
        let ms = layout::unix_ms(SystemTime::now());
        let mut k = 0u32;
        loop {
            let n = if k == 0 {
                format!("{short}.refused-{ms}")
            } else {
                format!("{short}.refused-{ms}-{k}")
            };
            if !taken(&n) {
                return self.layout.failed().join(n);
            }
            k += 1;
        }
    }

    /// Refuses an entry without running it: `failed/<target>/` gets
    /// `error.json` and the entry itself as `job` (whatever it is: a folder,
    /// a file, a symlink — nothing is followed).
    fn refuse(&self, entry: &Path, name: &str, e: &Error) {
        if let Err(err) = layout::check_real_dir(&self.layout.failed()) {
            eprintln!("pixtween watch: job {name}: cannot refuse it ({e}): {err}");
            return;
        }
        let stage = self.layout.failed().join(layout::temp_name("refuse"));
        if fs::create_dir(&stage).is_err() {
            return;
        }
        if fs::rename(entry, stage.join("job")).is_err() {
            let _ = fs::remove_dir(&stage);
            return;
        }
        let _ = layout::write_json(&stage.join("error.json"), &error_json(e, entry), true);
        let target = self.failed_target(name, false);
        if let Err(err) = fs::rename(&stage, &target) {
            eprintln!("pixtween watch: cannot publish {}: {err}", target.display());
            return;
        }
        let shown = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        eprintln!(
            "pixtween watch: job {name}: refused ({}) → failed/{shown}: {e}",
            e.kind().as_str()
        );
    }

    fn worker(&self) {
        loop {
            let id = {
                let mut q = lock(&self.queue);
                loop {
                    if self.stop.load(Ordering::SeqCst) {
                        return;
                    }
                    if let Some(id) = q.order.pop_front() {
                        q.set.remove(&id);
                        break id;
                    }
                    q = self
                        .wake
                        .wait_timeout(q, Duration::from_millis(200))
                        .map(|r| r.0)
                        .unwrap_or_else(|p| p.into_inner().0);
                }
            };
            if let Err(p) = catch_unwind(AssertUnwindSafe(|| self.process(&id))) {
                eprintln!(
                    "pixtween watch: job {id}: daemon error: {}",
                    panic_message(p.as_ref())
                );
                lock(&self.running).remove(&id);
            }
        }
    }

    /// Claims and runs one job from `new/<id>`.
    fn process(&self, id: &str) {
        let new = self.layout.new_dir().join(id);
        let cur = self.layout.cur().join(id);
        let dup = |what: &str| {
            Error::request(
                Path::new(id),
                Some("id".to_string()),
                format!("job id `{id}` is already used in {what}/"),
            )
        };
        for (dir, what) in [
            (self.layout.done(), "done"),
            (self.layout.failed(), "failed"),
            (self.layout.cur(), "cur"),
        ] {
            if exists(&dir.join(id)) {
                if exists(&new) {
                    self.refuse(&new, id, &dup(what));
                }
                return;
            }
        }
        if let Err(e) = layout::check_real_dir(&self.layout.cur()) {
            eprintln!("pixtween watch: job {id}: not claimed: {e}");
            return;
        }
        if let Err(e) = fs::rename(&new, &cur) {
            if e.kind() != std::io::ErrorKind::NotFound {
                if exists(&cur) && exists(&new) {
                    self.refuse(&new, id, &dup("cur"));
                } else {
                    self.vlog(format_args!("{id}: claim failed: {e}"));
                }
            }
            return;
        }
        let t0 = Instant::now();
        self.vlog(format_args!("{id}: claimed"));
        // From here on cur/<id> is ours. Check what was claimed, not before:
        // it is opened once (a symlink is not followed) and everything of
        // the job goes through this handle.
        let Ok(folder) = Folder::open(&cur) else {
            self.refuse(
                &cur,
                id,
                &Error::request(
                    Path::new(id),
                    None,
                    "a job must be a folder holding job.json",
                ),
            );
            return;
        };
        let files = folder.names().unwrap_or_default();
        if files.iter().any(|n| n == PRIVATE_DIR || n == "error.json") {
            let e = Error::request(
                &cur,
                None,
                "the job folder holds `.pixtween` or `error.json`, names pixtween writes itself",
            );
            self.refuse(&cur, id, &e);
            return;
        }
        let private_path = cur.join(PRIVATE_DIR);
        let private = match folder
            .create_dir(PRIVATE_DIR, 0o700)
            .map_err(|e| Error::output(&private_path, e))
            .and_then(|()| {
                folder
                    .open_dir(Path::new(PRIVATE_DIR))
                    .map_err(|e| e.into_output_error(&private_path))
            }) {
            Ok(p) => p,
            Err(e) => {
                self.fail(id, &files, &e, t0, "-");
                return;
            }
        };
        let owner = serde_json::to_vec_pretty(&self.me.owner(files.clone())).unwrap_or_default();
        if let Err(e) = private.write_atomic("owner.json", &owner, true) {
            self.fail(
                id,
                &files,
                &Error::output(&private_path.join("owner.json"), e),
                t0,
                "-",
            );
            return;
        }
        if let Err(e) = self.write_lease(&private, 0) {
            self.fail(
                id,
                &files,
                &Error::output(&private_path.join(LEASE_FILE), e),
                t0,
                "-",
            );
            return;
        }
        if let Some(bad) = files.iter().find(|n| job::is_reserved(n)) {
            let e = Error::request(
                &cur.join(bad),
                None,
                format!("the job folder may not hold `{bad}`: pixtween writes that name"),
            );
            self.fail(id, &files, &e, t0, "-");
            return;
        }
        lock(&self.running).insert(id.to_string());
        if let Ok(p) = private.try_clone() {
            lock(&self.leases).insert(id.to_string(), (p, 0));
        }
        let outcome = self.execute(id, &folder, &private);
        lock(&self.leases).remove(id);
        lock(&self.running).remove(id);
        let taken = || {
            exists(&self.layout.new_dir().join(id))
                || Self::read_owner(&cur).is_some_and(|o| o.token != self.me.token)
        };
        if !self.still_ours(&folder, &private) && taken() {
            eprintln!(
                "pixtween watch: job {id}: taken over by another daemon while it ran (its lease expired); this run's results are dropped"
            );
            return;
        }
        let cancel = self.layout.cancel().join(id);
        match outcome {
            Err((_, method)) | Ok((_, Prepared { method, .. })) if Self::removed(&cur, &files) => {
                Self::log_removed(id, &method);
            }
            Ok((summary, prep)) => match self.publish(id, &folder, &private, &prep, &files) {
                Ok(()) => eprintln!(
                    "pixtween watch: job {id}: done frames={} method={} {} ms",
                    summary.frames,
                    prep.method,
                    t0.elapsed().as_millis()
                ),
                Err(e) => self.fail(id, &files, &e, t0, &prep.method),
            },
            Err((Error::Cancelled, method))
                if self.stop.load(Ordering::SeqCst) && !exists(&cancel) =>
            {
                strip_to(&cur, &files);
                self.finish_requeue(&cur, id, "the daemon is stopping");
                let _ = method;
            }
            Err((e, method)) => self.fail(id, &files, &e, t0, &method),
        }
        let _ = fs::remove_file(&cancel);
    }

    /// Does this daemon still own the job it ran in `folder`? Not when
    /// another daemon took it over (a lease that expired while this one
    /// stalled): then the owner record in our private folder is gone (the
    /// taker removed it) or `cur/<id>` is another folder.
    fn still_ours(&self, folder: &Folder, private: &Folder) -> bool {
        let mine = private
            .open_file(Path::new("owner.json"))
            .ok()
            .and_then(|f| serde_json::from_reader::<_, Owner>(std::io::BufReader::new(f)).ok())
            .is_some_and(|o| o.token == self.me.token);
        let here = Folder::open(folder.path()).is_ok_and(|f| f.same_as(folder))
            && folder
                .open_dir(Path::new(PRIVATE_DIR))
                .is_ok_and(|p| p.same_as(private));
        mine && here
    }

    /// Is the job's folder `cur/<id>` gone, or being removed by a client
    /// (`rm -rf` takes a while)? Then nothing may be published from it: the
    /// daemon never removes `.pixtween/` (made at the claim) nor a file the
    /// job came with while the job runs, so one of them missing means a
    /// client is removing the folder. When every file the job came with is
    /// gone but the folder is there, the job's own writes (staging its output
    /// under `.pixtween/`) made it again: what the daemon made goes too.
    /// (Regression: a job deleted while it ran came back in `failed/`.)
    fn removed(cur: &Path, files: &[String]) -> bool {
        if !exists(cur) {
            return true;
        }
        let gone = |n: &str| fs::symlink_metadata(cur.join(n)).is_err();
        let missing = files.iter().filter(|n| gone(n)).count();
        if missing == 0 && !gone(PRIVATE_DIR) {
            return false;
        }
        if missing == files.len() {
            remove_any(&cur.join(PRIVATE_DIR));
            let _ = fs::remove_dir(cur);
        }
        true
    }

    /// The job's folder `cur/<id>` was removed while it ran.
    fn log_removed(id: &str, method: &str) {
        eprintln!(
            "pixtween watch: job {id}: its folder cur/{id} was removed while it ran (method={method}); nothing to publish"
        );
    }

    fn write_progress(&self, folder: &Folder, stage: &str, done: usize, total: usize) {
        let v = json!({"state": "running", "stage": stage, "frames_done": done, "frames_total": total,
                       "updated": layout::rfc3339(SystemTime::now())});
        let mut text = serde_json::to_vec_pretty(&v).unwrap_or_default();
        text.push(b'\n');
        if let Err(e) = folder.write_atomic("progress.json", &text, false) {
            self.vlog(format_args!("progress: {e}"));
        }
    }

    /// Prepares and runs a claimed job; panics become internal errors.
    fn execute(
        &self,
        id: &str,
        folder: &Folder,
        private_dir: &Folder,
    ) -> std::result::Result<(RunSummary, Prepared), (Error, String)> {
        let cancel = self.layout.cancel().join(id);
        let cur = folder.path();
        self.write_progress(folder, "prepare", 0, 0);
        if exists(&cancel) {
            return Err((Error::Cancelled, "-".into()));
        }
        if self.stop.load(Ordering::SeqCst) {
            return Err((Error::Cancelled, "-".into()));
        }
        let private = cur.join(PRIVATE_DIR);
        let prep = match catch_unwind(AssertUnwindSafe(|| {
            job::prepare_in(folder, &Path::new(PRIVATE_DIR).join("work"), &self.limits)
        })) {
            Ok(Ok(p)) => p,
            Ok(Err(e)) => return Err((e, "-".into())),
            Err(p) => {
                return Err((
                    Error::Internal(format!("panic: {}", panic_message(p.as_ref()))),
                    "-".into(),
                ));
            }
        };
        let last: Mutex<Option<(Instant, &'static str)>> = Mutex::new(None);
        let progress = |r: &ProgressReport| -> bool {
            let mut l = lock(&last);
            let due = match *l {
                None => true,
                Some((t, s)) => {
                    s != r.stage || t.elapsed() >= PROGRESS_EVERY || r.frames_done == r.frames_total
                }
            };
            if due {
                *l = Some((Instant::now(), r.stage));
                self.write_progress(folder, r.stage, r.frames_done, r.frames_total);
            }
            // A job folder removed while it runs: stop (the daemon reports it).
            !(self.stop.load(Ordering::SeqCst) || exists(&cancel) || !exists(&private))
        };
        let job = SealedJob {
            request: &prep.request,
            folder,
            out_parent: private_dir,
            out_name: "out",
        };
        let res = catch_unwind(AssertUnwindSafe(|| self.runner.run_sealed(&job, &progress)));
        match res {
            Ok(Ok(s)) => Ok((s, prep)),
            Ok(Err(e)) => Err((e, prep.method)),
            Err(p) => Err((
                Error::Internal(format!("panic: {}", panic_message(p.as_ref()))),
                prep.method,
            )),
        }
    }

    /// Moves the results next to the job's files (through the handles of
    /// the job folder and its private folder) and renames the folder into
    /// `done/`.
    fn publish(
        &self,
        id: &str,
        folder: &Folder,
        private_dir: &Folder,
        prep: &Prepared,
        files: &[String],
    ) -> Result<()> {
        let cur = folder.path();
        // A job folder emptied while it ran must not be published as done.
        let missing: Vec<&str> = files
            .iter()
            .filter(|n| !folder.exists(n))
            .map(String::as_str)
            .collect();
        if !missing.is_empty() {
            return Err(Error::Internal(format!(
                "the job's files {} disappeared while it ran",
                missing.join(", ")
            )));
        }
        let out = private_dir
            .open_dir(Path::new("out"))
            .map_err(|e| Error::Internal(format!("the engine wrote no output folder: {e}")))?;
        for name in out.names().map_err(|e| Error::output(out.path(), e))? {
            let target = cur.join(&name);
            if folder.exists(&name) {
                return Err(Error::request(
                    &target,
                    None,
                    "the job folder holds a file with the name of a result; rename it",
                ));
            }
            out.rename_to(&name, folder, &name, false)
                .map_err(|e| Error::output(&target, e))?;
        }
        if let Some(sidecar) = &prep.sidecar {
            let mut text = serde_json::to_vec_pretty(sidecar)
                .map_err(|e| Error::Internal(format!("json: {e}")))?;
            text.push(b'\n');
            folder
                .write_atomic(job::SIDECAR_FILE, &text, true)
                .map_err(|e| Error::output(&cur.join(job::SIDECAR_FILE), e))?;
        }
        let _ = folder.remove_tree(PRIVATE_DIR);
        let _ = folder.remove_tree("progress.json");
        // done/ unusable is the machine's fault (kind `io`); the OS error's
        // kind is kept so that a transient cause still says retry.
        let unpublishable = |e: std::io::Error| {
            Error::output(
                &self.layout.done(),
                std::io::Error::new(
                    e.kind(),
                    format!(
                        "the job ran but its results cannot be published into done/ ({e}); the job's own files are kept: resubmit it once done/ is usable"
                    ),
                ),
            )
        };
        layout::real_dir(&self.layout.done()).map_err(unpublishable)?;
        let done = self.layout.done().join(id);
        if exists(&done) {
            return Err(Error::Internal(format!(
                "done/{id} appeared while the job ran"
            )));
        }
        fs::rename(cur, &done).map_err(unpublishable)
    }

    /// Ends a claimed job in `failed/<id>/` with its own files and
    /// `error.json`.
    fn fail(&self, id: &str, files: &[String], e: &Error, t0: Instant, method: &str) {
        let cur = self.layout.cur().join(id);
        strip_to(&cur, files);
        if let Err(err) = layout::write_json(&cur.join("error.json"), &error_json(e, &cur), true) {
            // A folder being removed (`rm -rf` takes a while) vanishes
            // between the daemon's checks: say so once, not as a failure.
            if !exists(&cur) {
                Self::log_removed(id, method);
                return;
            }
            eprintln!("pixtween watch: job {id}: cannot write error.json: {err}");
        }
        let target = self.failed_target(id, true);
        let moved = layout::check_real_dir(&self.layout.failed())
            .map_err(|e| e.to_string())
            .and_then(|()| fs::rename(&cur, &target).map_err(|e| e.to_string()));
        if let Err(err) = moved {
            if !exists(&cur) {
                Self::log_removed(id, method);
                return;
            }
            // Nothing is lost: cur/<id> keeps the job's files and error.json,
            // and the next daemon on ROOT re-queues it at once (the owner
            // record, written again here, names a dead daemon by then).
            let private = cur.join(PRIVATE_DIR);
            if fs::create_dir(&private).is_ok() {
                let owner =
                    serde_json::to_value(self.me.owner(files.to_vec())).unwrap_or(Value::Null);
                let _ = layout::write_json(&private.join("owner.json"), &owner, true);
            }
            eprintln!(
                "pixtween watch: job {id}: {} ({e}); cannot move it to {}: {err}; it stays in cur/{id} and is re-queued when the daemon restarts",
                if e.kind() == ErrorKind::Cancelled {
                    "cancelled"
                } else {
                    "failed"
                },
                target.display()
            );
            return;
        }
        let kind = e.kind();
        let outcome = if kind == ErrorKind::Cancelled {
            "cancelled"
        } else {
            "failed"
        };
        eprintln!(
            "pixtween watch: job {id}: {outcome} ({}) method={method} {} ms: {e}",
            kind.as_str(),
            t0.elapsed().as_millis()
        );
    }
}
