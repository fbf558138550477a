//! The vehicle-input wire formats of `washout drive --udp-input URL`, one module per format with
//! its decoder and its encoder side by side (`washout send` encodes with the same definitions).
//! Every layout is specified once, in docs/protocols.md; the modules link to its sections.
//!
//! * [`wvm`]: our own `WVM1` packet and its authenticated form `WVM2` ("UDP vehicle input");
//! * [`beamng`]: BeamNG's MotionSim packet `BNG1` ("Simulator inputs");
//! * [`outsim`]: Live for Speed's OutSim packet ("Simulator inputs");
//! * [`preview_wire`]: the `WVP1`/`WVP2` preview datagram ("Preview channel");
//! * [`url`]: the `--udp-input` URL, which chooses the format and maps its axes onto ours;
//! * [`packet`]: what the formats share: the rejection reasons, the decoded channels and the
//!   axis mapping; [`key`]: the shared key of the authenticated forms.
pub mod beamng;
pub mod key;
pub mod outsim;
pub mod packet;
pub mod preview_wire;
pub mod url;
pub mod wvm;
