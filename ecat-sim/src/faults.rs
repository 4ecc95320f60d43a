//! Faults the emulated segment can inject (`--fault`, repeatable). Cycles are cyclic frames
//! (frames with an LRW) received, counted from 0 for the first one.
//!
//! | fault | effect |
//! |---|---|
//! | `drop@N:M` | cyclic frames N..N+M are lost: not answered, the plant not stepped |
//! | `wkc@N:M` | cyclic frames N..N+M come back with the LRW's working counter one too low |
//! | `leave-op@N:POS` | at cycle N SubDevice POS falls to SAFE-OP with the error flag and AL status code 0x001B (sync manager watchdog) and stops exchanging process data |
//! | `link-down@N` | from cycle N no frame is answered (the binary also sets its interface down) |
//! | `estop@N` | from cycle N the E-stop input is low |
//! | `identity:POS:FIELD=VALUE` | SubDevice POS's SII shows another `vendor`, `product` or `revision` than the rig file (VALUE decimal or 0x hex) |

use std::fmt;

/// The identity field an `identity:` fault changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdentityField {
    /// `vendor=`: the vendor ID.
    Vendor,
    /// `product=`: the product code.
    Product,
    /// `revision=`: the revision number.
    Revision,
}

/// One injected fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// `drop@N:M`.
    Drop {
        /// First cycle lost.
        at_cycle: u64,
        /// Frames lost.
        frames: u64,
    },
    /// `wkc@N:M`.
    WorkingCounter {
        /// First cycle with a low working counter.
        at_cycle: u64,
        /// Frames with a low working counter.
        frames: u64,
    },
    /// `leave-op@N:POS`.
    LeaveOp {
        /// Cycle at which it happens.
        at_cycle: u64,
        /// Position of the SubDevice.
        position: u16,
    },
    /// `link-down@N`.
    LinkDown {
        /// Cycle from which nothing is answered.
        at_cycle: u64,
    },
    /// `estop@N`.
    EStop {
        /// Cycle from which the E-stop input is low.
        at_cycle: u64,
    },
    /// `identity:POS:FIELD=VALUE`.
    Identity {
        /// Position of the SubDevice.
        position: u16,
        /// Field changed.
        field: IdentityField,
        /// Value its SII shows.
        value: u32,
    },
}

/// What is wrong with a `--fault` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FaultReason {
    /// Not one of the fault kinds.
    UnknownKind,
    /// `drop` and `wkc` need `@N:M`.
    ExpectedCycleAndCount,
    /// `leave-op` needs `@N:POS`.
    ExpectedCycleAndPosition,
    /// `link-down` and `estop` need `@N`.
    ExpectedCycle,
    /// `identity` needs `:POS:FIELD=VALUE`.
    ExpectedIdentity,
    /// A cycle, count or position that is not a non-negative integer.
    NotANumber,
    /// A frame count of zero.
    ZeroCount,
    /// `identity`'s field is not `vendor`, `product` or `revision`.
    UnknownIdentityField,
    /// The position is not a SubDevice of the rig's segment.
    NoSuchPosition {
        /// SubDevices in the segment.
        subdevices: usize,
    },
}

impl fmt::Display for FaultReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultReason::UnknownKind => write!(
                f,
                "unknown fault; expected drop@N:M, wkc@N:M, leave-op@N:POS, link-down@N, \
                 estop@N or identity:POS:vendor|product|revision=VALUE"
            ),
            FaultReason::ExpectedCycleAndCount => write!(f, "expected @CYCLE:FRAMES"),
            FaultReason::ExpectedCycleAndPosition => write!(f, "expected @CYCLE:POSITION"),
            FaultReason::ExpectedCycle => write!(f, "expected @CYCLE"),
            FaultReason::ExpectedIdentity => {
                write!(
                    f,
                    "expected identity:POSITION:vendor|product|revision=VALUE"
                )
            }
            FaultReason::NotANumber => write!(
                f,
                "a cycle, frame count, position or value is not a non-negative integer \
                 (decimal or 0x hex)"
            ),
            FaultReason::ZeroCount => write!(f, "the frame count must be at least 1"),
            FaultReason::UnknownIdentityField => {
                write!(f, "the identity field must be vendor, product or revision")
            }
            FaultReason::NoSuchPosition { subdevices } => write!(
                f,
                "no SubDevice at that position (the segment has {subdevices}, positions 0..{subdevices})"
            ),
        }
    }
}

/// A `--fault` value that could not be parsed: the value and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--fault {value:?}: {reason}")]
pub struct FaultError {
    /// The value given.
    pub value: String,
    /// What is wrong with it.
    pub reason: FaultReason,
}

fn number<T: TryFrom<u64>>(text: &str) -> Result<T, FaultReason> {
    let parsed = match text.strip_prefix("0x").or_else(|| text.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => text.parse::<u64>(),
    };
    parsed
        .ok()
        .and_then(|n| T::try_from(n).ok())
        .ok_or(FaultReason::NotANumber)
}

fn pair(rest: Option<&str>, shape: FaultReason) -> Result<(u64, u64), FaultReason> {
    let (a, b) = rest.and_then(|r| r.split_once(':')).ok_or(shape)?;
    Ok((number(a)?, number(b)?))
}

impl Fault {
    /// Parses one `--fault` value for a segment of `subdevices` SubDevices.
    ///
    /// # Errors
    /// [`FaultError`] naming the value and what is wrong with it.
    pub fn parse(value: &str, subdevices: usize) -> Result<Fault, FaultError> {
        Fault::parse_reason(value, subdevices).map_err(|reason| FaultError {
            value: value.to_string(),
            reason,
        })
    }

    fn parse_reason(value: &str, subdevices: usize) -> Result<Fault, FaultReason> {
        let position = |text: &str| -> Result<u16, FaultReason> {
            let position: u16 = number(text)?;
            if usize::from(position) < subdevices {
                Ok(position)
            } else {
                Err(FaultReason::NoSuchPosition { subdevices })
            }
        };
        if let Some(rest) = value.strip_prefix("identity:") {
            let (pos, assignment) = rest.split_once(':').ok_or(FaultReason::ExpectedIdentity)?;
            let (field, number_text) = assignment
                .split_once('=')
                .ok_or(FaultReason::ExpectedIdentity)?;
            let field = match field {
                "vendor" => IdentityField::Vendor,
                "product" => IdentityField::Product,
                "revision" => IdentityField::Revision,
                _ => return Err(FaultReason::UnknownIdentityField),
            };
            return Ok(Fault::Identity {
                position: position(pos)?,
                field,
                value: number(number_text)?,
            });
        }
        let (kind, rest) = match value.split_once('@') {
            Some((kind, rest)) => (kind, Some(rest)),
            None => (value, None),
        };
        match kind {
            "drop" | "wkc" => {
                let (at_cycle, frames) = pair(rest, FaultReason::ExpectedCycleAndCount)?;
                if frames == 0 {
                    return Err(FaultReason::ZeroCount);
                }
                Ok(if kind == "drop" {
                    Fault::Drop { at_cycle, frames }
                } else {
                    Fault::WorkingCounter { at_cycle, frames }
                })
            }
            "leave-op" => {
                let (at, pos) = rest
                    .and_then(|r| r.split_once(':'))
                    .ok_or(FaultReason::ExpectedCycleAndPosition)?;
                Ok(Fault::LeaveOp {
                    at_cycle: number(at)?,
                    position: position(pos)?,
                })
            }
            "link-down" | "estop" => {
                let at_cycle = number(rest.ok_or(FaultReason::ExpectedCycle)?)?;
                Ok(if kind == "estop" {
                    Fault::EStop { at_cycle }
                } else {
                    Fault::LinkDown { at_cycle }
                })
            }
            _ => Err(FaultReason::UnknownKind),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reason(value: &str) -> FaultReason {
        Fault::parse(value, 6).unwrap_err().reason
    }

    #[test]
    fn every_kind_parses() {
        assert_eq!(
            Fault::parse("drop@100:3", 6),
            Ok(Fault::Drop {
                at_cycle: 100,
                frames: 3
            })
        );
        assert_eq!(
            Fault::parse("wkc@0:1", 6),
            Ok(Fault::WorkingCounter {
                at_cycle: 0,
                frames: 1
            })
        );
        assert_eq!(
            Fault::parse("leave-op@50:3", 6),
            Ok(Fault::LeaveOp {
                at_cycle: 50,
                position: 3
            })
        );
        assert_eq!(
            Fault::parse("link-down@7", 6),
            Ok(Fault::LinkDown { at_cycle: 7 })
        );
        assert_eq!(Fault::parse("estop@9", 6), Ok(Fault::EStop { at_cycle: 9 }));
        assert_eq!(
            Fault::parse("identity:2:product=0x0C1F3052", 6),
            Ok(Fault::Identity {
                position: 2,
                field: IdentityField::Product,
                value: 0x0C1F_3052
            })
        );
        assert_eq!(
            Fault::parse("identity:0:revision=17", 6),
            Ok(Fault::Identity {
                position: 0,
                field: IdentityField::Revision,
                value: 17
            })
        );
    }

    #[test]
    fn malformed_values_say_what_is_wrong() {
        assert_eq!(reason("drop@100"), FaultReason::ExpectedCycleAndCount);
        assert_eq!(reason("drop@x:1"), FaultReason::NotANumber);
        assert_eq!(reason("wkc@1:0"), FaultReason::ZeroCount);
        assert_eq!(reason("leave-op@1"), FaultReason::ExpectedCycleAndPosition);
        assert_eq!(
            reason("leave-op@1:6"),
            FaultReason::NoSuchPosition { subdevices: 6 }
        );
        assert_eq!(reason("estop"), FaultReason::ExpectedCycle);
        assert_eq!(reason("estop@-1"), FaultReason::NotANumber);
        assert_eq!(
            reason("identity:1:serial=3"),
            FaultReason::UnknownIdentityField
        );
        assert_eq!(reason("identity:1"), FaultReason::ExpectedIdentity);
        assert_eq!(
            reason("identity:1:vendor=0x1_0000_0000"),
            FaultReason::NotANumber
        );
        assert_eq!(reason("explode@3"), FaultReason::UnknownKind);
        let message = Fault::parse("drop@x:1", 6).unwrap_err().to_string();
        assert!(message.starts_with("--fault \"drop@x:1\": "), "{message}");
    }
}
