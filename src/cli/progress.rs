//! A progress line on standard error for long commands: drawn only when standard error is a
//! terminal (and `CI` is not set), so pipes, files and CI logs stay quiet.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;

/// Counts finished items of a known total and draws `label [####----] i/n item`.
pub struct Progress {
    label: &'static str,
    draw: bool,
    /// Steps begun and the total.
    count: Mutex<(usize, usize)>,
}

const WIDTH: usize = 24;

impl Progress {
    /// A progress line labelled `label`, drawn only on a terminal; the job gives its total.
    pub fn new(label: &'static str) -> Self {
        let draw = std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
        Self {
            label,
            draw,
            count: Mutex::new((0, 0)),
        }
    }

    /// A progress line over `total` items.
    pub fn with_total(label: &'static str, total: usize) -> Self {
        let p = Self::new(label);
        geomimic::jobs::Progress::begin(&p, total);
        p
    }

    /// Erases the line for good.
    pub fn finish(self) {
        geomimic::jobs::Progress::clear(&self);
    }
}

impl geomimic::jobs::Progress for Progress {
    fn begin(&self, total: usize) {
        if let Ok(mut c) = self.count.lock() {
            *c = (0, total);
        }
    }

    fn step(&self, item: &str) {
        if !self.draw {
            return;
        }
        let Ok(mut c) = self.count.lock() else {
            return;
        };
        let (done, total) = *c;
        let filled = (done * WIDTH)
            .checked_div(total)
            .unwrap_or(WIDTH)
            .min(WIDTH);
        let bar: String = "#".repeat(filled) + &"-".repeat(WIDTH - filled);
        let mut e = std::io::stderr().lock();
        let _ = write!(
            e,
            "\r\x1b[2K{} [{bar}] {}/{total} {item}",
            self.label,
            done + 1
        );
        let _ = e.flush();
        c.0 += 1;
    }

    fn clear(&self) {
        if self.draw {
            let mut e = std::io::stderr().lock();
            let _ = write!(e, "\r\x1b[2K");
            let _ = e.flush();
        }
    }
}
