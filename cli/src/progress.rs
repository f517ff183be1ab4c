//! The compile's progress on stderr.
//!
//! Owns: the `pmsmc::progress` events drawn as an indicatif spinner with the elapsed time,
//! the stage and the table being chosen; shown once the compile has taken a second, and only
//! when stderr is a terminal (indicatif's stderr target is hidden otherwise, so a pipe or a
//! log file gets nothing). Must not: print anything else, or draw on stdout.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pmsmc::progress::{Event, Progress};
use std::cell::RefCell;
use std::time::{Duration, Instant};

/// How long a compile runs before its progress is drawn.
const SHOW_AFTER: Duration = Duration::from_secs(1);

pub struct Bar {
    start: Instant,
    /// `None` until shown; `Some(None)` when stderr is not a terminal (nothing is drawn).
    bar: RefCell<Option<Option<ProgressBar>>>,
}

impl Bar {
    pub fn new() -> Bar {
        Bar {
            start: Instant::now(),
            bar: RefCell::new(None),
        }
    }

    fn show(&self, msg: String) {
        let mut slot = self.bar.borrow_mut();
        if slot.is_none() {
            if self.start.elapsed() < SHOW_AFTER {
                return;
            }
            // the elapsed time counts from the compile's start, not the bar's
            let b = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr())
                .with_elapsed(self.start.elapsed());
            *slot = Some((!b.is_hidden()).then(|| {
                if let Ok(style) = ProgressStyle::with_template("{spinner} {elapsed:>3} {wide_msg}")
                {
                    b.set_style(style);
                }
                b.enable_steady_tick(Duration::from_millis(120));
                b
            }));
        }
        if let Some(Some(b)) = slot.as_ref() {
            b.set_message(msg);
        }
    }

    /// Clear the bar (before the command prints its results).
    pub fn finish(&self) {
        if let Some(Some(b)) = self.bar.borrow_mut().take() {
            b.finish_and_clear();
        }
    }
}

impl Progress for Bar {
    fn event(&self, e: Event<'_>) {
        match e {
            Event::Stage(s) => self.show(s.to_string()),
            Event::Table { name, done, total } => self.show(format!(
                "choosing the tables: {name}, current grid {} of {total}",
                done + 1
            )),
        }
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        self.finish();
    }
}
