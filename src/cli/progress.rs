//! Progress bars on stderr, drawn from what the library reports to an [`Observer`].

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::Mutex;
use stickslip::observe::{Observer, Task};

/// One progress bar per task, on stderr (hidden where stderr is not a terminal).
#[derive(Default)]
pub struct Bars {
    bar: Mutex<Option<ProgressBar>>,
}

impl Bars {
    /// No bar until a task starts.
    pub fn new() -> Bars {
        Bars::default()
    }
}

impl Observer for Bars {
    fn start(&self, task: &Task) {
        let bar = ProgressBar::with_draw_target(Some(task.total), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{prefix}} [{{elapsed_precise}}] {{bar:30}} {} {{pos}}/{{len}} {{msg}}",
                task.unit
            ))
            .expect("a valid template"),
        );
        bar.set_prefix(task.label.clone());
        *self.bar.lock().expect("the bar lock") = Some(bar);
    }

    fn advance(&self, units: u64, message: &str) {
        if let Some(bar) = self.bar.lock().expect("the bar lock").as_ref() {
            bar.inc(units);
            if !message.is_empty() {
                bar.set_message(message.to_string());
            }
        }
    }

    fn finish(&self) {
        if let Some(bar) = self.bar.lock().expect("the bar lock").take() {
            bar.finish_and_clear();
        }
    }

    fn warning(&self, message: &str) {
        match self.bar.lock().expect("the bar lock").as_ref() {
            Some(bar) => bar.println(format!("warning: {message}")),
            None => eprintln!("warning: {message}"),
        }
    }
}
