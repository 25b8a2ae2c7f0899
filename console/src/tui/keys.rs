//! Every key of the console and what it does: one table, which the footer and the help
//! overlay both draw, so that neither can show a key the other does not.

/// One key binding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Binding {
    /// The key as written on the screen.
    pub key: &'static str,
    /// What it does, in a word or two (the footer's).
    pub short: &'static str,
    /// What it does, in a sentence (the help's).
    pub long: &'static str,
    /// Whether the footer shows it at 80 columns.
    pub in_footer: bool,
}

/// The stop key's binding, first everywhere.
pub const STOP: Binding = Binding {
    key: "Space",
    short: "STOP",
    long: "Stop the robot and cancel the job, at any moment",
    in_footer: true,
};

/// Every binding, in the order the help lists them.
pub const BINDINGS: [Binding; 19] = [
    STOP,
    Binding {
        key: "d",
        short: "detect",
        long: "Find the fragments in the detection area and locate them",
        in_footer: true,
    },
    Binding {
        key: "↑↓ 0-9",
        short: "select",
        long: "Select a fragment: arrows move, digits type its number",
        in_footer: true,
    },
    Binding {
        key: "Enter",
        short: "guide",
        long: "Project the selected fragment's target outline and turn",
        in_footer: true,
    },
    Binding {
        key: "r",
        short: "robot",
        long: "The robot places the selected fragment (or goes on with it)",
        in_footer: true,
    },
    Binding {
        key: "h",
        short: "by hand",
        long: "The fragment is placed by hand: the camera measures it",
        in_footer: true,
    },
    Binding {
        key: "u",
        short: "undo",
        long: "Take back the selected fragment's placement",
        in_footer: false,
    },
    Binding {
        key: "s",
        short: "skip",
        long: "Leave the selected fragment out",
        in_footer: false,
    },
    Binding {
        key: "m",
        short: "mode",
        long: "Switch between manual and automatic mode",
        in_footer: false,
    },
    Binding {
        key: "a",
        short: "auto",
        long: "Automatic mode: robot places every fragment, stops at a failure",
        in_footer: false,
    },
    Binding {
        key: "c",
        short: "calibrate",
        long: "Calibrate camera, table, projector, hand-eye; robot moves (asks)",
        in_footer: false,
    },
    Binding {
        key: "t",
        short: "template",
        long: "Locate in the session's next template",
        in_footer: false,
    },
    Binding {
        key: "e",
        short: "export",
        long: "Export: assembled image, placements (JSON, CSV), calibration",
        in_footer: false,
    },
    Binding {
        key: "b",
        short: "bench",
        long: "A short locate benchmark: one page, every damage level",
        in_footer: false,
    },
    Binding {
        key: "n",
        short: "new",
        long: "Finish this session and start a new one (asks)",
        in_footer: false,
    },
    Binding {
        key: "l",
        short: "reconnect",
        long: "Try the robot and the projector again now",
        in_footer: false,
    },
    Binding {
        key: "Tab",
        short: "log",
        long: "Scroll the log back (Tab) and forward (Shift-Tab)",
        in_footer: false,
    },
    Binding {
        key: "?",
        short: "help",
        long: "Show or hide this help",
        in_footer: true,
    },
    Binding {
        key: "q",
        short: "quit",
        long: "Quit (asks while a job runs); the session is kept",
        in_footer: true,
    },
];
