//! Internal errors: a panic is our bug, never the user's problem. [`catch`] turns a panic in a
//! computation into a [`Fault`] with its message and place, so every command that builds can
//! report it and go on (`build` prints one line, `watch` keeps watching, `batch` reports the
//! building and builds the others, `lsp` keeps serving).
//!
//! Also here: cooperative cancellation (a batch's watchdog stops a building that runs past its
//! time at the next [`checkpoint`]) and the test-only fault trigger (`PROXYBUILD_TEST_FAULT`),
//! through which the tests make a build panic or hang on purpose.

use std::cell::{Cell, RefCell};
use std::panic::{AssertUnwindSafe, UnwindSafe};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Once, OnceLock, RwLock};

/// Why a computation did not finish.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fault {
    /// It panicked: a defect in proxybuild.
    Panic { message: String, file: String, line: u32 },
    /// It was cancelled at a [`checkpoint`] (a watchdog's time ran out).
    Cancelled,
}

impl Fault {
    /// The message and its place, `MESSAGE (FILE:LINE)` (without the place where unknown).
    pub fn detail(&self) -> String {
        match self {
            Fault::Panic { message, file, .. } if file.is_empty() => message.clone(),
            Fault::Panic { message, file, line } => format!("{message} ({file}:{line})"),
            Fault::Cancelled => "it ran past its time".into(),
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Panic { .. } => write!(f, "internal error: {}", self.detail()),
            Fault::Cancelled => write!(f, "cancelled: {}", self.detail()),
        }
    }
}

impl std::error::Error for Fault {}

/// What every report of an internal error adds: whose problem it is and what to do.
pub const REPORT_IT: &str = "this is a bug in proxybuild: please report it with the recipe and the shell";

/// The payload of a cancellation's unwinding.
struct Cancelled;

thread_local! {
    /// Inside how many [`catch`]es this thread is (the hook stays quiet inside one).
    static CATCHING: Cell<usize> = const { Cell::new(0) };
    /// The last panic's message and place on this thread, recorded by the hook.
    static LAST: RefCell<Option<(String, String, u32)>> = const { RefCell::new(None) };
    /// The cancellation flag of the work this thread does.
    static CANCEL: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// The last panic on any thread: a rayon task's panic is recorded on its own thread and carried
/// to the caller's, where [`catch`] finds its place here.
static LAST_ANYWHERE: std::sync::Mutex<Option<(String, String, u32)>> = std::sync::Mutex::new(None);

/// Whether the user asked for backtraces (`RUST_BACKTRACE` set and not `0`).
fn backtraces_asked() -> bool {
    static ASKED: OnceLock<bool> = OnceLock::new();
    *ASKED.get_or_init(|| std::env::var("RUST_BACKTRACE").is_ok_and(|v| v != "0"))
}

/// Installs the hook once: it records every panic's message and place for [`catch`], and prints
/// the standard message (with a backtrace where asked) only outside a `catch` or where
/// `RUST_BACKTRACE` asks for it.
fn install_hook() {
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if info.payload().is::<Cancelled>() {
                return;
            }
            let message = payload_text(info.payload());
            let (file, line) = info.location().map(|l| (l.file().to_string(), l.line())).unwrap_or_default();
            if let Ok(mut g) = LAST_ANYWHERE.lock() {
                *g = Some((message.clone(), file.clone(), line));
            }
            LAST.with(|l| *l.borrow_mut() = Some((message, file, line)));
            if CATCHING.with(Cell::get) == 0 || backtraces_asked() {
                previous(info);
            }
        }));
    });
}

fn payload_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "a panic without a message".into())
}

/// Runs `f`; a panic inside it (on this thread, or propagated to it from a rayon task) becomes
/// a [`Fault`], printed nowhere unless `RUST_BACKTRACE` asks.
pub fn catch<T>(f: impl FnOnce() -> T + UnwindSafe) -> Result<T, Fault> {
    install_hook();
    CATCHING.with(|c| c.set(c.get() + 1));
    LAST.with(|l| l.borrow_mut().take());
    let result = std::panic::catch_unwind(f);
    CATCHING.with(|c| c.set(c.get().saturating_sub(1)));
    result.map_err(|payload| {
        if payload.is::<Cancelled>() {
            return Fault::Cancelled;
        }
        // The hook saw this panic on this thread, or on another (a rayon task) whence it was
        // carried here: its place from whichever has the same message, else none.
        let message = payload_text(payload.as_ref());
        let here = LAST.with(|l| l.borrow_mut().take()).filter(|(m, ..)| *m == message);
        let anywhere = || LAST_ANYWHERE.lock().ok().and_then(|g| g.clone()).filter(|(m, ..)| *m == message);
        match here.or_else(anywhere) {
            Some((_, file, line)) => Fault::Panic { message, file, line },
            None => Fault::Panic { message, file: String::new(), line: 0 },
        }
    })
}

/// [`catch`] for a closure that borrows mutable state. The caller vouches that a panic leaves
/// nothing it goes on using half-changed (the engine forgets the recipe's kept build).
pub fn catch_mut<T>(f: impl FnOnce() -> T) -> Result<T, Fault> {
    catch(AssertUnwindSafe(f))
}

/// Runs `f` with `flag` as this thread's cancellation: once it is set, the next [`checkpoint`]
/// on this thread ends the work (as a [`Fault::Cancelled`] from the [`catch`] around it).
pub fn with_cancel<T>(flag: Arc<AtomicBool>, f: impl FnOnce() -> T) -> T {
    let before = CANCEL.with(|c| c.borrow_mut().replace(flag));
    struct Restore(Option<Arc<AtomicBool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let before = self.0.take();
            CANCEL.with(|c| *c.borrow_mut() = before);
        }
    }
    let _restore = Restore(before);
    f()
}

/// Ends the current work if its cancellation flag is set (a few nanoseconds otherwise: call it
/// once per slot, per cut wall, per loop turn that may run long).
#[inline]
pub fn checkpoint() {
    let cancelled = CANCEL.with(|c| c.borrow().as_ref().is_some_and(|f| f.load(Ordering::Relaxed)));
    if cancelled {
        install_hook();
        std::panic::panic_any(Cancelled);
    }
}

/// What `PROXYBUILD_TEST_FAULT` asks for: `panic:ID` (the build of `ID` panics), `hang:ID` (it
/// waits, passing checkpoints, until cancelled) or `spin:ID` (it waits without ever passing one,
/// as a runaway loop would). `ID` is the recipe's object, or its shell's file name; `*` is any
/// build. For the tests of each command's behaviour on an internal error: read once a process,
/// or set in one by [`set_test_fault`].
fn test_fault() -> &'static RwLock<Option<(String, String)>> {
    static FAULT: OnceLock<RwLock<Option<(String, String)>>> = OnceLock::new();
    FAULT.get_or_init(|| RwLock::new(std::env::var("PROXYBUILD_TEST_FAULT").ok().as_deref().and_then(parse_fault)))
}

fn parse_fault(v: &str) -> Option<(String, String)> {
    let (kind, id) = v.split_once(':')?;
    Some((kind.to_string(), id.to_string()))
}

/// Sets (or with `None` clears) the test fault of this process, as `PROXYBUILD_TEST_FAULT`
/// would: for in-process tests.
pub fn set_test_fault(spec: Option<&str>) {
    if let Ok(mut f) = test_fault().write() {
        *f = spec.and_then(parse_fault);
    }
}

/// The test-only fault trigger, called where a building is built (`object` the recipe's object,
/// `shell` its shell's file name). Does nothing unless a test fault names one of them.
pub fn test_trigger(object: Option<&str>, shell: Option<&str>) {
    let Some((kind, id)) = test_fault().read().ok().and_then(|f| f.clone()) else { return };
    if id != "*" && Some(id.as_str()) != object && Some(id.as_str()) != shell {
        return;
    }
    match kind.as_str() {
        "panic" => panic!("test fault: a panic on purpose (PROXYBUILD_TEST_FAULT)"),
        "hang" => loop {
            checkpoint();
            std::thread::sleep(std::time::Duration::from_millis(5));
        },
        "spin" => loop {
            std::thread::sleep(std::time::Duration::from_millis(50));
        },
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_a_fault_with_its_message_and_place() {
        let r: Result<(), Fault> = catch(|| {
            let v: Vec<f64> = Vec::new();
            let _ = v[3];
        });
        let Err(Fault::Panic { message, file, line }) = r else { panic!("{r:?}") };
        assert!(message.contains("index out of bounds"), "{message}");
        assert!(file.ends_with("fault.rs") && line > 0, "{file}:{line}");
        let shown = Fault::Panic { message, file, line }.to_string();
        assert!(shown.starts_with("internal error: index out of bounds") && shown.contains("fault.rs:"), "{shown}");
        assert_eq!(catch(|| 3), Ok(3));
    }

    #[test]
    fn a_panic_in_a_rayon_task_is_caught_on_the_caller() {
        let r = catch(|| {
            rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(|| {
                rayon::join(|| (), || panic!("in a task"));
            })
        });
        assert!(
            matches!(&r, Err(Fault::Panic { message, file, .. }) if message == "in a task" && file.ends_with("fault.rs")),
            "{r:?}"
        );
    }

    #[test]
    fn a_cancelled_flag_ends_the_work_at_its_next_checkpoint() {
        let flag = Arc::new(AtomicBool::new(false));
        let f2 = flag.clone();
        let r = catch(AssertUnwindSafe(|| {
            with_cancel(f2, || {
                for i in 0.. {
                    checkpoint();
                    if i == 10 {
                        flag.store(true, Ordering::Relaxed);
                    }
                }
            })
        }));
        assert_eq!(r, Err(Fault::Cancelled));
        // Outside the work the flag no longer applies.
        checkpoint();
    }
}
