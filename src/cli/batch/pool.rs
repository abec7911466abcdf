//! The batch's workers and the supervisor that watches them.
//!
//! Each worker is a thread with its own engine that takes buildings from the reader's channel,
//! tells the supervisor when it starts one and hands it the report line when done. A building is
//! built under [`proxybuild::fault::catch`]: a panic in it (our bug) becomes its `failed` line and
//! the worker goes on. The supervisor (the calling thread) writes the lines in input order and is
//! the watchdog: a building still running after `--building-timeout` is reported `timed_out`,
//! its worker is told to stop (at its next checkpoint, a few milliseconds for a slot loop) and
//! is replaced by a fresh one, so the batch goes on at full strength even if that thread never
//! comes back (it is not waited for). A worker whose thread ends while it holds a building (it
//! cannot, short of an abort) has that building reported `failed` and is replaced too. So no
//! building can hang the batch, and no line is ever missing from the report.

use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use proxybuild::engine::Engine;

use super::report::{Previous, ReportWriter};
use super::{BuildSetup, Failure, ReportLine, Summary, Work};

/// How often the supervisor looks at the workers when no line comes.
const TICK: Duration = Duration::from_millis(100);

/// What the workers and the reader tell the supervisor.
pub(super) enum Event {
    /// Worker `worker` took building `seq`.
    Started { worker: usize, seq: usize, id: String, input: String },
    /// Worker `worker` built it: its line.
    Done { worker: usize, seq: usize, line: Box<ReportLine> },
    /// The reader is done: `total` buildings in all.
    Read { total: usize },
}

/// What every worker shares.
pub(super) struct Shared {
    pub work: Mutex<mpsc::Receiver<Work>>,
    pub setup: BuildSetup,
    pub previous: Mutex<Previous>,
}

struct InFlight {
    seq: usize,
    since: Instant,
    id: String,
    input: String,
}

struct Worker {
    handle: JoinHandle<()>,
    /// Set when the worker is let go (its building timed out): it stops at its next checkpoint
    /// and takes no more work.
    cancel: Arc<AtomicBool>,
    in_flight: Option<InFlight>,
    /// Let go, or found ended: no longer counted.
    gone: bool,
}

/// Starts worker number `index` with `engine`.
fn spawn(index: usize, engine: Engine, shared: Arc<Shared>, events: mpsc::Sender<Event>) -> Result<Worker, Failure> {
    let cancel = Arc::new(AtomicBool::new(false));
    let flag = cancel.clone();
    let handle = std::thread::Builder::new()
        .name(format!("batch-{index}"))
        .spawn(move || {
            let mut engine = engine;
            let mut work = || {
                proxybuild::fault::with_cancel(flag.clone(), || work_loop(index, &mut engine, &shared, &events, &flag))
            };
            // The workers already keep the cores busy: each building's prediction runs on its
            // worker alone (a one-thread pool) rather than cut across the shared pool.
            match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
                Ok(pool) => pool.install(work),
                Err(_) => work(),
            }
        })
        .map_err(|e| Failure { code: 1, error: anyhow::anyhow!("cannot start a batch worker: {e}") })?;
    Ok(Worker { handle, cancel, in_flight: None, gone: false })
}

fn work_loop(index: usize, engine: &mut Engine, shared: &Shared, events: &mpsc::Sender<Event>, cancel: &AtomicBool) {
    loop {
        if cancel.load(Ordering::Relaxed) {
            return;
        }
        // A worker that died holding the lock (it cannot: nothing in `recv` panics) would have
        // poisoned it; the channel itself is still whole.
        let next = shared.work.lock().unwrap_or_else(PoisonError::into_inner).recv();
        let Ok(w) = next else { return };
        let (seq, id, input) = (w.seq, w.id.clone(), w.input.display().to_string());
        let started = Event::Started { worker: index, seq, id: id.clone(), input: input.clone() };
        if events.send(started).is_err() {
            return;
        }
        let t = Instant::now();
        let line = match proxybuild::fault::catch_mut(|| super::build_one(engine, w, &shared.setup, &shared.previous)) {
            Ok(line) => line,
            Err(fault) => ReportLine::failed(id, input, fault.to_string(), super::ms(t)),
        };
        // Let go meanwhile: the supervisor has reported this building already.
        if cancel.load(Ordering::Relaxed) {
            return;
        }
        if events.send(Event::Done { worker: index, seq, line: Box::new(line) }).is_err() {
            return;
        }
    }
}

/// The pool at work: its workers, the report they feed, and how to make a worker anew.
pub(super) struct Pool<'a> {
    workers: Vec<Worker>,
    shared: Arc<Shared>,
    events_tx: mpsc::Sender<Event>,
    events: mpsc::Receiver<Event>,
    make_engine: &'a dyn Fn() -> Result<Engine, Failure>,
    timeout: Option<Duration>,
    /// How many buildings the reader handed over (once it is done), and how many the workers took.
    total: Option<usize>,
    started: usize,
    /// Buildings reported by the watchdog, whose late lines are dropped.
    overdue: HashSet<usize>,
    /// Ticks in a row with nothing heard and nothing in flight (see [`Pool::settle`]).
    quiet: usize,
    /// Tests only (`PROXYBUILD_TEST_SUPERVISOR_LAG_MS`): the supervisor sleeps this long after
    /// each event it hears, as on a loaded machine, so the workers run ahead of it.
    lag: Option<Duration>,
}

impl<'a> Pool<'a> {
    /// Starts a worker for each engine.
    pub(super) fn start(
        engines: Vec<Engine>,
        shared: Arc<Shared>,
        make_engine: &'a dyn Fn() -> Result<Engine, Failure>,
        timeout: Option<Duration>,
    ) -> Result<Pool<'a>, Failure> {
        let (events_tx, events) = mpsc::channel();
        let mut pool = Pool {
            workers: Vec::new(),
            shared,
            events_tx,
            events,
            make_engine,
            timeout,
            total: None,
            started: 0,
            overdue: HashSet::new(),
            quiet: 0,
            lag: std::env::var("PROXYBUILD_TEST_SUPERVISOR_LAG_MS")
                .ok()
                .and_then(|v| v.parse().ok())
                .map(Duration::from_millis),
        };
        for engine in engines {
            pool.add(engine)?;
        }
        Ok(pool)
    }

    /// Where the reader says it is done.
    pub(super) fn events(&self) -> mpsc::Sender<Event> {
        self.events_tx.clone()
    }

    fn add(&mut self, engine: Engine) -> Result<(), Failure> {
        let w = spawn(self.workers.len(), engine, self.shared.clone(), self.events_tx.clone())?;
        self.workers.push(w);
        Ok(())
    }

    /// Every building read has been taken by a worker: nothing waits in the channel.
    fn work_is_over(&self) -> bool {
        self.total.is_some_and(|t| self.started >= t)
    }

    /// Writes every building's line into `report` as they come, watching the workers, until the
    /// reader is done and every building it read has its line.
    pub(super) fn supervise(mut self, mut report: ReportWriter) -> Result<Summary, Failure> {
        while self.total.is_none_or(|t| report.written() < t) {
            // Nothing for a tick is `Err` (the pool holds a sender itself, so never disconnected).
            let heard = match self.events.recv_timeout(TICK) {
                Ok(event) => {
                    self.hear(event, &mut report)?;
                    if let Some(lag) = self.lag {
                        std::thread::sleep(lag);
                    }
                    true
                }
                Err(_) => false,
            };
            self.watch(&mut report)?;
            self.settle(&mut report, heard)?;
        }
        report.finish()
    }

    fn hear(&mut self, event: Event, report: &mut ReportWriter) -> Result<(), Failure> {
        match event {
            Event::Started { worker, seq, id, input } => {
                self.started += 1;
                self.workers[worker].in_flight = Some(InFlight { seq, since: Instant::now(), id, input });
            }
            Event::Done { worker, seq, line } => {
                let w = &mut self.workers[worker];
                if w.in_flight.as_ref().is_some_and(|f| f.seq == seq) {
                    w.in_flight = None;
                }
                if !self.overdue.remove(&seq) {
                    report.accept(seq, *line)?;
                }
            }
            Event::Read { total } => self.total = Some(total),
        }
        Ok(())
    }

    /// The watchdog's round: a building past its time is reported `timed_out` and its worker let
    /// go; a worker whose thread ended holding a building has it reported `failed`; each is
    /// replaced while work remains, and one is started wherever none is left.
    fn watch(&mut self, report: &mut ReportWriter) -> Result<(), Failure> {
        // A worker that ended sent everything it had to say before it ended, but the supervisor
        // may not have heard it yet (its last building's line, the normal end of the batch): hear
        // it all first, so that only a worker that really ended holding a building counts as
        // stopped. (Without this a loaded machine reported finished buildings as failed.)
        if self.workers.iter().any(|w| !w.gone && w.handle.is_finished()) {
            while let Ok(event) = self.events.try_recv() {
                self.hear(event, report)?;
            }
        }
        let now = Instant::now();
        let mut lost = 0;
        for w in self.workers.iter_mut().filter(|w| !w.gone) {
            let ended = w.handle.is_finished();
            let late = self.timeout.zip(w.in_flight.as_ref()).is_some_and(|(t, f)| now - f.since > t);
            if !(late || ended) {
                continue;
            }
            w.gone = true;
            w.cancel.store(true, Ordering::Relaxed);
            lost += 1;
            // Ended between buildings: the channel is closed (the normal end), or it died.
            let Some(f) = w.in_flight.take() else { continue };
            let ms = (now - f.since).as_secs_f64() * 1e3;
            let line = if late && !ended {
                self.overdue.insert(f.seq);
                let secs = self.timeout.map_or(0.0, |t| t.as_secs_f64());
                let why = format!("timed out: still building after {secs} s (--building-timeout); the batch went on");
                let mut l = ReportLine::failed(f.id, f.input, why, ms);
                l.state = "timed_out";
                l
            } else {
                ReportLine::failed(f.id, f.input, "internal error: its worker stopped".into(), ms)
            };
            report.accept(f.seq, line)?;
        }
        if self.work_is_over() {
            return Ok(());
        }
        let live = self.workers.iter().filter(|w| !w.gone).count();
        for _ in 0..if live == 0 { lost.max(1) } else { lost } {
            let engine = (self.make_engine)()?;
            self.add(engine)?;
        }
        Ok(())
    }

    /// Once every building read has been taken by a worker and three ticks in a row brought
    /// nothing with no building in flight, a building still without a line was lost (its worker
    /// ended without a word, which it cannot short of an abort): it is reported `failed`, so the
    /// report always completes. (Buildings still queued are not lost: a worker takes them, and
    /// [`Pool::watch`] starts one where none is left.)
    fn settle(&mut self, report: &mut ReportWriter, heard: bool) -> Result<(), Failure> {
        let in_flight = self.workers.iter().any(|w| !w.gone && w.in_flight.is_some());
        self.quiet = if heard || in_flight || !self.work_is_over() { 0 } else { self.quiet + 1 };
        let Some(total) = self.total.filter(|_| self.quiet >= 3) else { return Ok(()) };
        for seq in report.written()..total {
            if !report.has(seq) {
                let why = "internal error: lost by its worker".to_string();
                report.accept(seq, ReportLine::failed(format!("building {seq}"), String::new(), why, 0.0))?;
            }
        }
        Ok(())
    }
}
