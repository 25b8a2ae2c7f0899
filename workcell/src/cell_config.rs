//! The `folio-workcell` process's configuration (`--config cell.toml`): the page on the
//! table, the simulated UR3's address and ports, the cell port, and the projector's socket.
//! Every key is optional; an unknown key or a value out of range is an error naming the key
//! and the file.

use crate::cell_protocol::DEFAULT_CELL_PORT;
use crate::page::MAX_PIECES;
use folio_eval::damage::DamageLevel;
use folio_robot::sim::SimConfig;
use serde::Deserialize;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};

/// The simulated robot's time scale may be at most this many times real time.
pub const MAX_TIME_SCALE: f64 = 100.0;

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct CellConfig {
    /// The page torn on the table.
    pub page: PageConfig,
    /// The simulated UR3.
    pub robot: RobotConfig,
    /// The cell port (camera frames and the person's hands).
    pub cell: CellPortConfig,
    /// The headless projector.
    pub projector: ProjectorConfig,
}

/// `[page]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PageConfig {
    /// The reference page the world tears.
    pub template: PathBuf,
    /// Pieces, 1 to [`MAX_PIECES`].
    pub fragments: usize,
    /// Seed of the tear, damage, scatter and camera noise.
    pub seed: u64,
    /// Damage: none, medium, strong, very-strong.
    pub damage: DamageLevel,
    /// Whether the pieces lie on the table from the start; otherwise they wait in their
    /// envelope for `LAYOUT` (the calibration wants an empty felt).
    pub laid_out: bool,
}

impl Default for PageConfig {
    fn default() -> Self {
        Self {
            template: PathBuf::from("data/references/handwritten/letter-1882.jpg"),
            fragments: 10,
            seed: 1,
            damage: DamageLevel::Medium,
            laid_out: false,
        }
    }
}

/// `[robot]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// The address its servers bind.
    pub host: IpAddr,
    /// Dashboard server port.
    pub dashboard_port: u16,
    /// Secondary interface port.
    pub secondary_port: u16,
    /// RTDE port.
    pub rtde_port: u16,
    /// Simulated seconds per wall-clock second, above 0 and at most [`MAX_TIME_SCALE`].
    pub time_scale: f64,
}

impl Default for RobotConfig {
    /// The simulator's own defaults: UR's ports on loopback, real time.
    fn default() -> Self {
        let sim = SimConfig::default();
        Self {
            host: sim.host,
            dashboard_port: sim.dashboard_port,
            secondary_port: sim.secondary_port,
            rtde_port: sim.rtde_port,
            time_scale: sim.time_scale,
        }
    }
}

/// `[cell]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CellPortConfig {
    /// Where the cell port listens.
    pub listen: SocketAddr,
    /// Seconds a silent client is kept, at least 1.
    pub idle_timeout_s: u64,
}

impl Default for CellPortConfig {
    fn default() -> Self {
        Self {
            listen: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), DEFAULT_CELL_PORT),
            idle_timeout_s: 600,
        }
    }
}

/// `[projector]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ProjectorConfig {
    /// The overlay socket consoles send scenes to; by default `folio-projector.sock` in the
    /// user's runtime folder (or the temporary folder).
    pub socket: Option<PathBuf>,
}

impl ProjectorConfig {
    /// The socket path to use.
    pub fn socket_path(&self) -> PathBuf {
        self.socket.clone().unwrap_or_else(|| {
            dirs::runtime_dir()
                .unwrap_or_else(std::env::temp_dir)
                .join("folio-projector.sock")
        })
    }
}

impl CellConfig {
    /// Reads and checks `path`; the error names the file and the key.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read it: {e}", path.display()))?;
        let config: Self = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        config.check().map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(config)
    }

    /// What is out of range, naming the key.
    pub fn check(&self) -> Result<(), String> {
        if !(1..=MAX_PIECES).contains(&self.page.fragments) {
            return Err(format!(
                "page.fragments must be 1 to {MAX_PIECES}, not {}",
                self.page.fragments
            ));
        }
        let scale = self.robot.time_scale;
        if !(scale.is_finite() && scale > 0.0 && scale <= MAX_TIME_SCALE) {
            return Err(format!(
                "robot.time_scale must be above 0 and at most {MAX_TIME_SCALE}, not {scale}"
            ));
        }
        if self.cell.idle_timeout_s == 0 {
            return Err("cell.idle_timeout_s must be at least 1".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<CellConfig, String> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cell.toml");
        std::fs::write(&path, text).unwrap();
        CellConfig::load(&path)
    }

    #[test]
    fn an_empty_file_is_the_defaults_and_keys_override_them() {
        assert_eq!(load("").unwrap(), CellConfig::default());
        let config = load("[page]\nfragments = 4\ndamage = \"strong\"\n[robot]\nrtde_port = 0\n").unwrap();
        assert_eq!(config.page.fragments, 4);
        assert_eq!(config.page.damage, DamageLevel::Strong);
        assert_eq!(config.robot.rtde_port, 0);
        assert_eq!(config.robot.dashboard_port, 29999);
    }

    #[test]
    fn bad_keys_and_values_are_named_with_the_file() {
        for (text, says) in [
            ("[page]\nfragmens = 4\n", "fragmens"),
            ("[page]\nfragments = 0\n", "page.fragments"),
            ("[robot]\ntime_scale = 500.0\n", "robot.time_scale"),
            ("[cell]\nlisten = \"nowhere\"\n", "listen"),
            ("[cell]\nidle_timeout_s = 0\n", "cell.idle_timeout_s"),
            ("[page]\ndamage = \"scorched\"\n", "damage"),
        ] {
            let error = load(text).unwrap_err();
            assert!(error.contains("cell.toml") && error.contains(says), "{text}: {error}");
        }
        let missing = CellConfig::load(Path::new("/nonexistent/cell.toml")).unwrap_err();
        assert!(missing.contains("/nonexistent/cell.toml"), "{missing}");
    }
}
