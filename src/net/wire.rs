//! The wire format: every message is a four-byte header, `R` `D` and the format version as a
//! little-endian u16, followed by one CBOR item (RFC 8949) that serde writes from
//! [`super::Payload`]. A receiver reads the header first, so a message of a version it does not
//! know is refused by its version, not misread. Camera images travel as CBOR byte strings (the
//! colour bytes, and the depth as little-endian u16), not as arrays of numbers.

use serde::{Deserialize, Serialize, de::DeserializeOwned};

use crate::msg::{CameraFrame, CameraImage, ColorFrame, Intrinsics, Msg, RgbdFrame};

/// The format version this build writes and reads.
pub const FORMAT_VERSION: u16 = 2;

const MAGIC: [u8; 2] = *b"RD";

/// A message that could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// Shorter than the header, or not robotd's header.
    #[error("not a robotd message ({len} bytes, header {head:02x?})")]
    NotOurs { len: usize, head: Vec<u8> },
    /// A version this build does not read.
    #[error("format version {got}, but this robotd reads version {FORMAT_VERSION}")]
    Version { got: u16 },
    /// The CBOR item is malformed, truncated or not the expected shape.
    #[error("malformed message: {0}")]
    Malformed(String),
}

/// Writes `value` with the header.
pub fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    // Serialising plain data into a Vec cannot fail.
    ciborium::into_writer(value, &mut out).expect("messages serialise");
    out
}

/// Reads a value written by [`encode`], checking the header and that nothing follows the item.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, WireError> {
    if bytes.len() < 4 || bytes[..2] != MAGIC {
        return Err(WireError::NotOurs {
            len: bytes.len(),
            head: bytes[..bytes.len().min(4)].to_vec(),
        });
    }
    let got = u16::from_le_bytes([bytes[2], bytes[3]]);
    if got != FORMAT_VERSION {
        return Err(WireError::Version { got });
    }
    let mut rest = &bytes[4..];
    let value =
        ciborium::from_reader(&mut rest).map_err(|e| WireError::Malformed(e.to_string()))?;
    if !rest.is_empty() {
        return Err(WireError::Malformed(format!(
            "{} bytes after the message",
            rest.len()
        )));
    }
    Ok(value)
}

/// A topic's message on the wire: a camera frame with its images as byte strings, any other
/// message as serde writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WireMsg {
    /// A camera frame.
    Frame(WireFrame),
    /// Any other message.
    Msg(Msg),
}

/// A camera frame on the wire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireFrame {
    seq: u64,
    stamp_us: u64,
    intrinsics: Intrinsics,
    #[serde(with = "serde_bytes")]
    rgb: Vec<u8>,
    /// Depth (mm) as little-endian u16, for an RGB-D frame.
    depth_le: Option<serde_bytes::ByteBuf>,
}

impl From<&Msg> for WireMsg {
    fn from(m: &Msg) -> Self {
        match m {
            Msg::CameraFrame(f) => {
                let (intrinsics, rgb, depth) = match &f.image {
                    CameraImage::Rgbd(i) => (i.intrinsics, &i.rgb, Some(&i.depth_mm)),
                    CameraImage::Color(i) => (i.intrinsics, &i.rgb, None),
                };
                WireMsg::Frame(WireFrame {
                    seq: f.seq,
                    stamp_us: f.stamp_us,
                    intrinsics,
                    rgb: rgb.clone(),
                    depth_le: depth.map(|d| {
                        serde_bytes::ByteBuf::from(
                            d.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>(),
                        )
                    }),
                })
            }
            m => WireMsg::Msg(m.clone()),
        }
    }
}

impl WireMsg {
    /// The message, checked: an image's bytes must fill its intrinsics' size.
    pub fn into_msg(self) -> Result<Msg, WireError> {
        match self {
            WireMsg::Msg(m) => Ok(m),
            WireMsg::Frame(f) => {
                let px = f.intrinsics.width as usize * f.intrinsics.height as usize;
                if f.rgb.len() != 3 * px {
                    return Err(WireError::Malformed(format!(
                        "a {}x{} frame with {} colour bytes",
                        f.intrinsics.width,
                        f.intrinsics.height,
                        f.rgb.len()
                    )));
                }
                let image = match f.depth_le {
                    Some(d) => {
                        if d.len() != 2 * px {
                            return Err(WireError::Malformed(format!(
                                "a {}x{} frame with {} depth bytes",
                                f.intrinsics.width,
                                f.intrinsics.height,
                                d.len()
                            )));
                        }
                        CameraImage::Rgbd(RgbdFrame {
                            intrinsics: f.intrinsics,
                            rgb: f.rgb,
                            depth_mm: d
                                .chunks_exact(2)
                                .map(|b| u16::from_le_bytes([b[0], b[1]]))
                                .collect(),
                        })
                    }
                    None => CameraImage::Color(ColorFrame {
                        intrinsics: f.intrinsics,
                        rgb: f.rgb,
                    }),
                };
                Ok(Msg::CameraFrame(CameraFrame {
                    seq: f.seq,
                    stamp_us: f.stamp_us,
                    image,
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{JointCommand, JointTarget};

    fn frame(w: u32, h: u32) -> Msg {
        let px = (w * h) as usize;
        Msg::CameraFrame(CameraFrame {
            seq: 3,
            stamp_us: 99_000,
            image: CameraImage::Rgbd(RgbdFrame {
                intrinsics: Intrinsics {
                    fx: 500.0,
                    fy: 500.0,
                    cx: 1.5,
                    cy: 1.0,
                    width: w,
                    height: h,
                },
                rgb: (0..3 * px).map(|i| (i * 7 % 256) as u8).collect(),
                depth_mm: (0..px).map(|i| (i * 1031 % 65536) as u16).collect(),
            }),
        })
    }

    #[test]
    fn messages_round_trip_exactly() {
        for m in [
            frame(4, 3),
            Msg::JointCommand(JointCommand {
                targets: vec![Some(JointTarget::Position(0.1 + 0.2)), None],
            }),
        ] {
            let bytes = encode(&WireMsg::from(&m));
            let back: WireMsg = decode(&bytes).unwrap();
            assert_eq!(back.into_msg().unwrap(), m);
        }
    }

    #[test]
    fn frames_travel_as_bytes() {
        // 640 x 480 RGB-D: 5 bytes a pixel, and a few hundred of header and intrinsics.
        let bytes = encode(&WireMsg::from(&frame(640, 480)));
        let raw = 640 * 480 * 5;
        assert!(
            bytes.len() >= raw && bytes.len() < raw + 512,
            "{}",
            bytes.len()
        );
    }

    #[test]
    fn bad_bytes_are_refused_not_misread() {
        let good = encode(&WireMsg::from(&frame(4, 3)));
        assert!(matches!(
            decode::<WireMsg>(b"hello"),
            Err(WireError::NotOurs { .. })
        ));
        // Another version, older or newer, is refused by its number.
        for other in [FORMAT_VERSION - 1, FORMAT_VERSION + 1] {
            let mut v = good.clone();
            v[2..4].copy_from_slice(&other.to_le_bytes());
            assert_eq!(
                decode::<WireMsg>(&v),
                Err(WireError::Version { got: other })
            );
        }
        for cut in [5, good.len() / 2, good.len() - 1] {
            assert!(matches!(
                decode::<WireMsg>(&good[..cut]),
                Err(WireError::Malformed(_))
            ));
        }
        let mut longer = good.clone();
        longer.push(0);
        assert!(matches!(
            decode::<WireMsg>(&longer),
            Err(WireError::Malformed(_))
        ));
        // A frame whose bytes do not fill its size is malformed, not a panic later.
        let WireMsg::Frame(mut f) = WireMsg::from(&frame(4, 3)) else {
            unreachable!()
        };
        f.rgb.pop();
        assert!(matches!(
            WireMsg::Frame(f).into_msg(),
            Err(WireError::Malformed(_))
        ));
    }
}
