//! Watching and stopping a run from outside: a [`Cancel`] token, checked between the stages and
//! between the improvement's steps, and a [`Progress`] sink that hears each stage begin and end.
//! Neither changes the cage: a run that is not cancelled gives the same bytes with or without
//! them.

use crate::error::Error;
use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A flag another thread sets to stop a run ([`Cancel::cancel`]). Clones share the flag. The
/// run checks it before every stage and between the improvement's steps, and then ends with
/// [`Error::Cancelled`]; no step is cut in the middle, so the longest wait is one step.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A token not yet cancelled.
    pub fn new() -> Cancel {
        Cancel::default()
    }

    /// Asks every run holding this token (or a clone) to stop at its next check.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// True once [`Cancel::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Hears `(stage, fraction)`: the stage's name (`"voxelize"`, `"tree"`, `"refine"`, `"merge"`,
/// `"handles"`, `"union"`, `"improve"`, `"verify"`) and how much of it is done, 0 when it begins
/// and 1 when it ends, with steps between for the improvement. Called on the thread that runs
/// the stage, which may be a helper thread of the run.
pub type Progress = Arc<dyn Fn(&str, f64) + Send + Sync>;

/// How a run is watched: an optional [`Cancel`] token and an optional [`Progress`] sink.
/// `Default` is neither.
#[derive(Clone, Default)]
pub struct Control {
    /// Checked between stages and steps.
    pub cancel: Option<Cancel>,
    /// Told of each stage.
    pub progress: Option<Progress>,
}

impl Control {
    /// `Err(Error::Cancelled)` once the token is cancelled.
    pub fn check(&self) -> Result<(), Error> {
        match &self.cancel {
            Some(c) if c.is_cancelled() => Err(Error::Cancelled),
            _ => Ok(()),
        }
    }

    /// Tells the sink that `stage` is `fraction` done.
    pub fn report(&self, stage: &str, fraction: f64) {
        if let Some(p) = &self.progress {
            p(stage, fraction);
        }
    }

    /// Runs `stage` after a check, told to the sink as begun and ended, and adds its wall-clock
    /// time to `slot`.
    pub(crate) fn stage<T>(
        &self,
        name: &str,
        slot: &mut f64,
        stage: impl FnOnce() -> T,
    ) -> Result<T, Error> {
        self.check()?;
        self.report(name, 0.0);
        let out = super::timed(slot, stage);
        self.report(name, 1.0);
        Ok(out)
    }
}

impl fmt::Debug for Control {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Control")
            .field("cancel", &self.cancel)
            .field("progress", &self.progress.as_ref().map(|_| "Fn"))
            .finish()
    }
}
