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
    long: "Stop the robot and cancel the job under way, at any moment",
    in_footer: true,
};

/// Every binding, in the order the help lists them.
pub const BINDINGS: [Binding; 19] = [
    STOP,
    Binding {
        key: "d",
        short: "detect",
        long: "Take a frame, find the fragments in the detection area and locate them",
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
        long: "Project the selected fragment's target: its outline and orientation",
        in_footer: true,
    },
    Binding {
        key: "r",
        short: "robot",
        long: "Have the robot place the selected fragment (or go on with its interrupted placement)",
        in_footer: true,
    },
    Binding {
        key: "h",
        short: "by hand",
        long: "Say the selected fragment is placed by hand; the camera measures it",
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
        long: "Leave the selected fragment out of the session",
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
        long: "Automatic: the robot places every located fragment in turn (asks first; stops at the first failure)",
        in_footer: false,
    },
    Binding {
        key: "c",
        short: "calibrate",
        long: "Calibrate the cell: camera, table, projector, hand-eye (the robot moves; asks first)",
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
        long: "Export the session: assembled image, placements (JSON, CSV), calibration",
        in_footer: false,
    },
    Binding {
        key: "b",
        short: "bench",
        long: "Run a short locate benchmark (one document, every damage level) with progress",
        in_footer: false,
    },
    Binding {
        key: "n",
        short: "new",
        long: "Finish this session and start a new one (asks first)",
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
        long: "Quit the console (asks first while a job runs); the session is kept",
        in_footer: true,
    },
];
