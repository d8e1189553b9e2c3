//! Autopilot flavours: how each encodes "offboard rate control" in
//! `HEARTBEAT.custom_mode` and how it is requested with `MAV_CMD_DO_SET_MODE`.
//!
//! * **PX4**: `custom_mode = main_mode << 16 | sub_mode << 24`; Offboard is main
//!   mode 6, requested with `DO_SET_MODE(param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
//!   param2 = 6)`. Hold (the failsafe the emulator falls back to) is
//!   `AUTO` (4) / `LOITER` (3).
//! * **ArduPilot Copter**: `custom_mode` is the mode number; body-rate
//!   `SET_ATTITUDE_TARGET` is accepted in `GUIDED_NOGPS` (20), which the bridge
//!   requests, and in `GUIDED` (4), which it also accepts as engaged. Thrust is
//!   read as thrust (not climb rate) only with `GUID_OPTIONS` bit 3 set
//!   (docs/flying.md).

use mavlink::dialects::common::MavAutopilot;

/// PX4's main mode number of Offboard.
pub const PX4_MAIN_MODE_OFFBOARD: u32 = 6;
/// PX4's main mode number of the AUTO modes.
pub const PX4_MAIN_MODE_AUTO: u32 = 4;
/// PX4's AUTO sub mode Loiter (Hold).
pub const PX4_SUB_MODE_AUTO_LOITER: u32 = 3;
/// ArduPilot Copter's GUIDED mode number.
pub const ARDUPILOT_GUIDED: u32 = 4;
/// ArduPilot Copter's LOITER mode number.
pub const ARDUPILOT_LOITER: u32 = 5;
/// ArduPilot Copter's GUIDED_NOGPS mode number.
pub const ARDUPILOT_GUIDED_NOGPS: u32 = 20;

/// The autopilot software on the other end of a vehicle link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autopilot {
    /// PX4 (`MAV_AUTOPILOT_PX4`).
    Px4,
    /// ArduPilot (`MAV_AUTOPILOT_ARDUPILOTMEGA`), Copter mode numbers.
    ArduPilot,
}

impl Autopilot {
    /// The flavour announced in a HEARTBEAT, if it is one the bridge can engage.
    pub fn from_mav(autopilot: MavAutopilot) -> Option<Self> {
        match autopilot {
            MavAutopilot::MAV_AUTOPILOT_PX4 => Some(Self::Px4),
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Some(Self::ArduPilot),
            _ => None,
        }
    }

    /// The value announced in a HEARTBEAT.
    pub fn to_mav(self) -> MavAutopilot {
        match self {
            Self::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
            Self::ArduPilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        }
    }

    /// A short name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Px4 => "PX4",
            Self::ArduPilot => "ArduPilot",
        }
    }

    /// `custom_mode` of the offboard rate-control mode the bridge requests.
    pub fn offboard_custom_mode(self) -> u32 {
        match self {
            Self::Px4 => PX4_MAIN_MODE_OFFBOARD << 16,
            Self::ArduPilot => ARDUPILOT_GUIDED_NOGPS,
        }
    }

    /// `custom_mode` of the position-hold mode (the emulator's failsafe).
    pub fn hold_custom_mode(self) -> u32 {
        match self {
            Self::Px4 => PX4_MAIN_MODE_AUTO << 16 | PX4_SUB_MODE_AUTO_LOITER << 24,
            Self::ArduPilot => ARDUPILOT_LOITER,
        }
    }

    /// `param2` of `MAV_CMD_DO_SET_MODE` for the offboard mode (PX4's main
    /// mode, ArduPilot's mode number).
    pub fn offboard_command_mode(self) -> f32 {
        match self {
            Self::Px4 => PX4_MAIN_MODE_OFFBOARD as f32,
            Self::ArduPilot => ARDUPILOT_GUIDED_NOGPS as f32,
        }
    }

    /// Whether a HEARTBEAT's `custom_mode` is a mode in which body-rate
    /// setpoints fly the vehicle.
    pub fn is_offboard(self, custom_mode: u32) -> bool {
        match self {
            Self::Px4 => (custom_mode >> 16) & 0xff == PX4_MAIN_MODE_OFFBOARD,
            Self::ArduPilot => {
                custom_mode == ARDUPILOT_GUIDED_NOGPS || custom_mode == ARDUPILOT_GUIDED
            }
        }
    }

    /// The `custom_mode` a `DO_SET_MODE` command's `param2` (and `param3`, PX4's
    /// sub mode) asks for.
    pub fn custom_mode_from_command(self, param2: f32, param3: f32) -> u32 {
        let main = param2.max(0.0) as u32;
        match self {
            Self::Px4 => (main & 0xff) << 16 | (param3.max(0.0) as u32 & 0xff) << 24,
            Self::ArduPilot => main,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_custom_mode_layout() {
        let px4 = Autopilot::Px4;
        assert_eq!(px4.offboard_custom_mode(), 393_216);
        assert!(px4.is_offboard(393_216));
        // Offboard with a (meaningless) sub mode is still Offboard.
        assert!(px4.is_offboard(393_216 | 1 << 24));
        assert!(!px4.is_offboard(px4.hold_custom_mode()));
        assert_eq!(px4.hold_custom_mode(), 4 << 16 | 3 << 24);
        assert_eq!(
            px4.custom_mode_from_command(px4.offboard_command_mode(), 0.0),
            393_216
        );
        assert_eq!(
            px4.custom_mode_from_command(4.0, 3.0),
            px4.hold_custom_mode()
        );
    }

    #[test]
    fn ardupilot_mode_numbers() {
        let ap = Autopilot::ArduPilot;
        assert_eq!(ap.offboard_custom_mode(), 20);
        assert!(ap.is_offboard(20) && ap.is_offboard(4));
        assert!(!ap.is_offboard(5) && !ap.is_offboard(0));
        assert_eq!(ap.custom_mode_from_command(20.0, 0.0), 20);
        assert_eq!(
            Autopilot::from_mav(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA),
            Some(ap)
        );
        assert_eq!(
            Autopilot::from_mav(MavAutopilot::MAV_AUTOPILOT_INVALID),
            None
        );
        assert_eq!(Autopilot::from_mav(ap.to_mav()), Some(ap));
    }
}
