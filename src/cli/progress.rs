//! A progress line on standard error for long commands: drawn only when standard error is a
//! terminal (and `CI` is not set), so pipes, files and CI logs stay quiet.

use std::io::{IsTerminal, Write};

/// Counts finished items of a known total and draws `label [####----] i/n item`.
pub struct Progress {
    label: &'static str,
    total: usize,
    done: usize,
    draw: bool,
}

const WIDTH: usize = 24;

impl Progress {
    /// A progress line over `total` items; drawn only on a terminal.
    pub fn new(label: &'static str, total: usize) -> Self {
        let draw = std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
        Self {
            label,
            total,
            done: 0,
            draw,
        }
    }

    /// Shows that `item` (the next one) is being worked on.
    pub fn step(&mut self, item: &str) {
        if !self.draw {
            return;
        }
        let filled = (self.done * WIDTH).checked_div(self.total).unwrap_or(WIDTH);
        let bar: String = "#".repeat(filled) + &"-".repeat(WIDTH - filled);
        let mut e = std::io::stderr().lock();
        let _ = write!(
            e,
            "\r\x1b[2K{} [{bar}] {}/{} {item}",
            self.label,
            self.done + 1,
            self.total
        );
        let _ = e.flush();
        self.done += 1;
    }

    /// Erases the line (before other output is printed).
    pub fn clear(&self) {
        if self.draw {
            let mut e = std::io::stderr().lock();
            let _ = write!(e, "\r\x1b[2K");
            let _ = e.flush();
        }
    }

    /// Erases the line for good.
    pub fn finish(self) {
        self.clear();
    }
}
