//! Moog 6DOF2000E-compatible Ethernet protocol (UDP, big-endian), length mode.
//!
//! Command frame, host → base, 32 bytes:
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | `u32` command word ([`CommandWord`]) |
//! | 4..28 | six `f32`: actuator lengths (length mode) |
//! | 28..32 | `u32` spare (sent as 0, ignored on receipt) |
//!
//! Response frame, base → host, 40 bytes:
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | `u32` latched faults ([`Faults`]) |
//! | 4..8 | `u32` discrete I/O |
//! | 8..12 | `u32` machine state ([`MachineState`], low nibble; the other bits are ignored) |
//! | 12..36 | six `f32` feedback: actuator lengths |
//! | 36..40 | `u32` spare |
//!
//! # Length mapping
//!
//! In length mode the six floats are **absolute cylinder lengths, joint centre to joint centre,
//! in metres**: `L_i = v0_i + v_i` with `v0_i` the platform's neutral cylinder length and `v_i`
//! the piston displacement of eq. 6 ([`lengths_from_displacements`],
//! [`displacements_from_lengths`]). Both ends must use the same platform file. (`f32` resolves
//! about 0.1 µm at 1.4 m.)
//!
//! Decoding never panics: wrong sizes, unknown command words or states and non-finite floats
//! are typed [`ProtocolError`]s.

use nalgebra::Vector6;
use washout_kinematics::{Platform, LEGS};

use crate::Faults;

/// Size of a command frame, bytes.
pub const COMMAND_LEN: usize = 32;
/// Size of a response frame, bytes.
pub const RESPONSE_LEN: usize = 40;

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ProtocolError {
    /// The datagram has the wrong size.
    #[error("frame of {got} bytes, expected exactly {expected}")]
    WrongLength {
        /// Bytes received.
        got: usize,
        /// Bytes a valid frame has.
        expected: usize,
    },
    /// The command word is none of the known ones.
    #[error("unknown command word {0}")]
    UnknownCommand(u32),
    /// The machine state's low nibble is none of the known states.
    #[error("unknown machine state {0} (low nibble of the state word)")]
    UnknownState(u32),
    /// A float is NaN or infinite.
    #[error("float {index} of the frame is not finite")]
    NonFinite {
        /// Index 0..6 of the float.
        index: usize,
    },
}

/// Command words of the command frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommandWord {
    /// 220: disable the base.
    Disable,
    /// 210: ramp down to park.
    Park,
    /// 180: engage (rise to neutral).
    Engage,
    /// 175: start.
    Start,
    /// 172: the floats are actuator lengths.
    LengthMode,
    /// 170: the floats are degrees of freedom (roll, pitch, heave, surge, yaw, lateral).
    DofMode,
    /// 160: reset latched faults.
    Reset,
    /// 150: inhibit.
    Inhibit,
    /// 140: motion-drive-algorithm mode.
    MdaMode,
    /// 130: new position (the floats are the setpoint).
    NewPosition,
}

impl CommandWord {
    /// The wire value.
    pub fn code(self) -> u32 {
        match self {
            CommandWord::Disable => 220,
            CommandWord::Park => 210,
            CommandWord::Engage => 180,
            CommandWord::Start => 175,
            CommandWord::LengthMode => 172,
            CommandWord::DofMode => 170,
            CommandWord::Reset => 160,
            CommandWord::Inhibit => 150,
            CommandWord::MdaMode => 140,
            CommandWord::NewPosition => 130,
        }
    }

    /// From the wire value.
    pub fn from_code(code: u32) -> Result<CommandWord, ProtocolError> {
        Ok(match code {
            220 => CommandWord::Disable,
            210 => CommandWord::Park,
            180 => CommandWord::Engage,
            175 => CommandWord::Start,
            172 => CommandWord::LengthMode,
            170 => CommandWord::DofMode,
            160 => CommandWord::Reset,
            150 => CommandWord::Inhibit,
            140 => CommandWord::MdaMode,
            130 => CommandWord::NewPosition,
            other => return Err(ProtocolError::UnknownCommand(other)),
        })
    }
}

/// Machine states reported in the response (low nibble of the state word).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MachineState {
    /// 0: powering up.
    PowerUp,
    /// 1: idle (parked, ready to engage).
    Idle,
    /// 2: standby (rising to neutral after ENGAGE; the emulator reports its engage ramp so).
    Standby,
    /// 3: engaged, following commands.
    Engaged,
    /// 7: parking.
    Parking,
    /// 8: fault 1 (needs park and restart).
    Fault1,
    /// 9: fault 2 (recovers with RESET).
    Fault2,
    /// 10: fault 3 (needs park and restart).
    Fault3,
    /// 11: disabled.
    Disabled,
    /// 12: inhibited.
    Inhibited,
}

impl MachineState {
    /// The wire value.
    pub fn code(self) -> u32 {
        match self {
            MachineState::PowerUp => 0,
            MachineState::Idle => 1,
            MachineState::Standby => 2,
            MachineState::Engaged => 3,
            MachineState::Parking => 7,
            MachineState::Fault1 => 8,
            MachineState::Fault2 => 9,
            MachineState::Fault3 => 10,
            MachineState::Disabled => 11,
            MachineState::Inhibited => 12,
        }
    }

    /// From the state word (only its low nibble is read).
    pub fn from_word(word: u32) -> Result<MachineState, ProtocolError> {
        Ok(match word & 0x0F {
            0 => MachineState::PowerUp,
            1 => MachineState::Idle,
            2 => MachineState::Standby,
            3 => MachineState::Engaged,
            7 => MachineState::Parking,
            8 => MachineState::Fault1,
            9 => MachineState::Fault2,
            10 => MachineState::Fault3,
            11 => MachineState::Disabled,
            12 => MachineState::Inhibited,
            other => return Err(ProtocolError::UnknownState(other)),
        })
    }

    /// The backend-independent state: Idle → Parked, Standby → Engaging, Engaged, Parking,
    /// Fault1..3 → Fault, PowerUp/Disabled/Inhibited → Unavailable.
    pub fn rig_state(self) -> crate::RigState {
        use crate::RigState as R;
        match self {
            MachineState::Idle => R::Parked,
            MachineState::Standby => R::Engaging,
            MachineState::Engaged => R::Engaged,
            MachineState::Parking => R::Parking,
            MachineState::Fault1 | MachineState::Fault2 | MachineState::Fault3 => R::Fault,
            MachineState::PowerUp | MachineState::Disabled | MachineState::Inhibited => {
                R::Unavailable
            }
        }
    }

    /// What a base in `state` reports: Parked → Idle, Engaging → Standby, Engaged, Parking,
    /// Fault → Fault2 (recoverable with RESET), Offline/Unavailable → PowerUp.
    pub fn from_rig_state(state: crate::RigState) -> MachineState {
        use crate::RigState as R;
        match state {
            R::Parked => MachineState::Idle,
            R::Engaging => MachineState::Standby,
            R::Engaged => MachineState::Engaged,
            R::Parking => MachineState::Parking,
            R::Fault => MachineState::Fault2,
            R::Offline | R::Unavailable => MachineState::PowerUp,
        }
    }
}

/// A host → base command frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandFrame {
    /// The command word.
    pub command: CommandWord,
    /// Six actuator lengths (length mode), m.
    pub values: [f32; LEGS],
}

/// A base → host response frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponseFrame {
    /// Latched fault bits.
    pub faults: Faults,
    /// Discrete I/O word (passed through, unused by this crate).
    pub discrete_io: u32,
    /// Machine state.
    pub state: MachineState,
    /// Six measured actuator lengths (length mode), m.
    pub values: [f32; LEGS],
}

fn be_u32(b: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn floats(b: &[u8], at: usize) -> Result<[f32; LEGS], ProtocolError> {
    let mut out = [0.0f32; LEGS];
    for (index, v) in out.iter_mut().enumerate() {
        *v = f32::from_bits(be_u32(b, at + 4 * index));
        if !v.is_finite() {
            return Err(ProtocolError::NonFinite { index });
        }
    }
    Ok(out)
}

fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_be_bytes());
}

impl CommandFrame {
    /// The 32 wire bytes (spare = 0).
    pub fn encode(&self) -> [u8; COMMAND_LEN] {
        let mut b = [0u8; COMMAND_LEN];
        put_u32(&mut b, 0, self.command.code());
        for (i, v) in self.values.iter().enumerate() {
            put_u32(&mut b, 4 + 4 * i, v.to_bits());
        }
        b
    }

    /// Parse a datagram; exactly [`COMMAND_LEN`] bytes, a known command word, finite floats.
    pub fn decode(bytes: &[u8]) -> Result<CommandFrame, ProtocolError> {
        if bytes.len() != COMMAND_LEN {
            return Err(ProtocolError::WrongLength {
                got: bytes.len(),
                expected: COMMAND_LEN,
            });
        }
        let command = CommandWord::from_code(be_u32(bytes, 0))?;
        Ok(CommandFrame {
            command,
            values: floats(bytes, 4)?,
        })
    }
}

impl ResponseFrame {
    /// The 40 wire bytes (spare = 0).
    pub fn encode(&self) -> [u8; RESPONSE_LEN] {
        let mut b = [0u8; RESPONSE_LEN];
        put_u32(&mut b, 0, self.faults.0);
        put_u32(&mut b, 4, self.discrete_io);
        put_u32(&mut b, 8, self.state.code());
        for (i, v) in self.values.iter().enumerate() {
            put_u32(&mut b, 12 + 4 * i, v.to_bits());
        }
        b
    }

    /// Parse a datagram; exactly [`RESPONSE_LEN`] bytes, a known state, finite floats.
    pub fn decode(bytes: &[u8]) -> Result<ResponseFrame, ProtocolError> {
        if bytes.len() != RESPONSE_LEN {
            return Err(ProtocolError::WrongLength {
                got: bytes.len(),
                expected: RESPONSE_LEN,
            });
        }
        Ok(ResponseFrame {
            faults: Faults(be_u32(bytes, 0)),
            discrete_io: be_u32(bytes, 4),
            state: MachineState::from_word(be_u32(bytes, 8))?,
            values: floats(bytes, 12)?,
        })
    }
}

/// Length-mode floats for displacements `v`: `L_i = v0_i + v_i`, m.
pub fn lengths_from_displacements(platform: &Platform, v: &Vector6<f64>) -> [f32; LEGS] {
    std::array::from_fn(|i| (platform.v0[i] + v[i]) as f32)
}

/// Displacements from length-mode floats: `v_i = L_i - v0_i`, m.
pub fn displacements_from_lengths(platform: &Platform, lengths: &[f32; LEGS]) -> Vector6<f64> {
    Vector6::from_fn(|i, _| lengths[i] as f64 - platform.v0[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_bytes_by_hand() {
        // NEW_POSITION = 130 = 0x82; 1.0f32 = 0x3F800000, -2.5 = 0xC0200000, 0.5 = 0x3F000000,
        // 0 = 0, 1.5 = 0x3FC00000, -1.0 = 0xBF800000.
        let f = CommandFrame {
            command: CommandWord::NewPosition,
            values: [1.0, -2.5, 0.5, 0.0, 1.5, -1.0],
        };
        let expected: [u8; 32] = [
            0x00, 0x00, 0x00, 0x82, // command word
            0x3F, 0x80, 0x00, 0x00, // 1.0
            0xC0, 0x20, 0x00, 0x00, // -2.5
            0x3F, 0x00, 0x00, 0x00, // 0.5
            0x00, 0x00, 0x00, 0x00, // 0.0
            0x3F, 0xC0, 0x00, 0x00, // 1.5
            0xBF, 0x80, 0x00, 0x00, // -1.0
            0x00, 0x00, 0x00, 0x00, // spare
        ];
        assert_eq!(f.encode(), expected);
        assert_eq!(CommandFrame::decode(&expected).unwrap(), f);
    }

    #[test]
    fn response_bytes_by_hand() {
        // faults ESTOP|WATCHDOG = 0x8080, io 0x0102, state FAULT2 = 9 with junk in the high
        // nibbles (0xF0 -> ignored), lengths 1.25 = 0x3FA00000, 2.0 = 0x40000000, -0.75 = 0xBF400000,
        // 1.0, 0.25 = 0x3E800000, 3.0 = 0x40400000; spare 0xDEADBEEF (ignored).
        let bytes: [u8; 40] = [
            0x00, 0x00, 0x80, 0x80, 0x00, 0x00, 0x01, 0x02, 0x00, 0x00, 0x00, 0xF9, 0x3F, 0xA0,
            0x00, 0x00, 0x40, 0x00, 0x00, 0x00, 0xBF, 0x40, 0x00, 0x00, 0x3F, 0x80, 0x00, 0x00,
            0x3E, 0x80, 0x00, 0x00, 0x40, 0x40, 0x00, 0x00, 0xDE, 0xAD, 0xBE, 0xEF,
        ];
        let r = ResponseFrame::decode(&bytes).unwrap();
        assert_eq!(r.faults, Faults::ESTOP.with(Faults::WATCHDOG));
        assert_eq!(r.discrete_io, 0x0102);
        assert_eq!(r.state, MachineState::Fault2);
        assert_eq!(r.values, [1.25, 2.0, -0.75, 1.0, 0.25, 3.0]);
        // Re-encoding writes the state's plain code and a zero spare.
        let mut canonical = bytes;
        canonical[11] = 0x09;
        canonical[36..].copy_from_slice(&[0, 0, 0, 0]);
        assert_eq!(r.encode(), canonical);
    }

    #[test]
    fn every_code_round_trips() {
        let words = [220, 210, 180, 175, 172, 170, 160, 150, 140, 130];
        for w in words {
            assert_eq!(CommandWord::from_code(w).unwrap().code(), w);
        }
        let states = [0, 1, 2, 3, 7, 8, 9, 10, 11, 12];
        for s in states {
            assert_eq!(MachineState::from_word(s).unwrap().code(), s);
        }
        for s in [4, 5, 6, 13, 14, 15] {
            assert_eq!(
                MachineState::from_word(s),
                Err(ProtocolError::UnknownState(s))
            );
        }
        for w in [0, 1, 129, 131, 221, u32::MAX] {
            assert_eq!(
                CommandWord::from_code(w),
                Err(ProtocolError::UnknownCommand(w))
            );
        }
    }

    #[test]
    fn frames_round_trip() {
        let mut seed = 0x1234_5678_u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        for k in 0..200 {
            let values: [f32; 6] =
                std::array::from_fn(|_| (next() as f32 / u32::MAX as f32 - 0.5) * 4.0);
            let cmd = CommandFrame {
                command: CommandWord::from_code([130, 180, 210, 160][k % 4]).unwrap(),
                values,
            };
            assert_eq!(CommandFrame::decode(&cmd.encode()).unwrap(), cmd);
            let resp = ResponseFrame {
                faults: Faults(next()),
                discrete_io: next(),
                state: MachineState::from_word([0, 1, 2, 3, 7, 8, 9, 10, 11, 12][k % 10]).unwrap(),
                values,
            };
            assert_eq!(ResponseFrame::decode(&resp.encode()).unwrap(), resp);
        }
    }

    #[test]
    fn bad_frames_are_typed_errors() {
        let good = CommandFrame {
            command: CommandWord::Park,
            values: [1.0; 6],
        }
        .encode();
        assert_eq!(
            CommandFrame::decode(&good[..31]),
            Err(ProtocolError::WrongLength {
                got: 31,
                expected: 32
            })
        );
        assert_eq!(
            CommandFrame::decode(&[]),
            Err(ProtocolError::WrongLength {
                got: 0,
                expected: 32
            })
        );
        let mut long = [0u8; 33];
        long[..32].copy_from_slice(&good);
        assert_eq!(
            CommandFrame::decode(&long),
            Err(ProtocolError::WrongLength {
                got: 33,
                expected: 32
            })
        );
        // A response is not a command and vice versa.
        let resp = ResponseFrame {
            faults: Faults::NONE,
            discrete_io: 0,
            state: MachineState::Idle,
            values: [1.0; 6],
        }
        .encode();
        assert!(matches!(
            CommandFrame::decode(&resp),
            Err(ProtocolError::WrongLength { .. })
        ));
        assert!(matches!(
            ResponseFrame::decode(&good),
            Err(ProtocolError::WrongLength { .. })
        ));
        // NaN and infinity in float 2 (bytes 12..16 of a command, 20..24 of a response).
        let mut nan = good;
        nan[12..16].copy_from_slice(&f32::NAN.to_bits().to_be_bytes());
        assert_eq!(
            CommandFrame::decode(&nan),
            Err(ProtocolError::NonFinite { index: 2 })
        );
        let mut inf = resp;
        inf[20..24].copy_from_slice(&f32::INFINITY.to_bits().to_be_bytes());
        assert_eq!(
            ResponseFrame::decode(&inf),
            Err(ProtocolError::NonFinite { index: 2 })
        );
        // Garbage: every byte pattern of the right size either decodes or is a typed error.
        let mut seed = 99u32;
        for _ in 0..2000 {
            let mut b = [0u8; 40];
            for x in b.iter_mut() {
                seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                *x = (seed >> 16) as u8;
            }
            let _ = ResponseFrame::decode(&b);
            let _ = CommandFrame::decode(&b[..32]);
            assert!(
                CommandFrame::decode(&b[..32]).is_err(),
                "random command word should be unknown"
            );
        }
    }

    #[test]
    fn length_mapping_is_v0_plus_v() {
        let p = Platform::default_ifv();
        let v = Vector6::new(0.1, -0.2, 0.0, 0.33, -0.33, 0.05);
        let l = lengths_from_displacements(&p, &v);
        for i in 0..LEGS {
            assert!((l[i] as f64 - (p.v0[i] + v[i])).abs() < 1e-6);
        }
        let back = displacements_from_lengths(&p, &l);
        assert!((back - v).amax() < 2e-7);
    }
}
