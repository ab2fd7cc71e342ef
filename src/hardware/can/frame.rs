//! CAN 2.0A data frames and their length on the wire.

/// A CAN 2.0A data frame: an 11-bit identifier and 0 to 8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u16,
    len: u8,
    data: [u8; 8],
}

/// Why a frame could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The identifier does not fit in 11 bits.
    #[error("CAN id {0:#x} does not fit in 11 bits")]
    IdTooLarge(u16),
    /// More than 8 data bytes.
    #[error("{0} data bytes: a CAN 2.0 frame carries at most 8")]
    TooLong(usize),
}

impl CanFrame {
    /// A frame with identifier `id` carrying `data`.
    pub fn new(id: u16, data: &[u8]) -> Result<Self, FrameError> {
        if id > 0x7FF {
            return Err(FrameError::IdTooLarge(id));
        }
        if data.len() > 8 {
            return Err(FrameError::TooLong(data.len()));
        }
        let mut d = [0; 8];
        d[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            len: data.len() as u8,
            data: d,
        })
    }

    /// The 11-bit identifier (lower is higher priority in arbitration).
    pub fn id(&self) -> u16 {
        self.id
    }

    /// The data bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }

    /// The bits from SOF to the end of the data field, before stuffing (19 + 8n).
    fn header_and_data_bits(&self) -> impl Iterator<Item = bool> + '_ {
        let sof = std::iter::once(false);
        let id = (0..11).rev().map(move |i| (self.id >> i) & 1 == 1);
        // RTR = 0 (data frame), IDE = 0 (standard id), r0 = 0.
        let ctrl = [false, false, false].into_iter();
        let dlc = (0..4).rev().map(move |i| (self.len >> i) & 1 == 1);
        let data = self
            .data()
            .iter()
            .flat_map(|&b| (0..8).rev().map(move |i| (b >> i) & 1 == 1));
        sof.chain(id).chain(ctrl).chain(dlc).chain(data)
    }

    /// The frame's CRC-15 (polynomial 0x4599), over SOF to the end of the data field.
    pub fn crc15(&self) -> u16 {
        let mut crc: u16 = 0;
        for bit in self.header_and_data_bits() {
            let next = bit ^ ((crc >> 14) & 1 == 1);
            crc = (crc << 1) & 0x7FFF;
            if next {
                crc ^= 0x4599;
            }
        }
        crc
    }

    /// Stuff bits the transmitter inserts: after five equal bits in a row, one of the opposite
    /// value, over SOF to the end of the CRC sequence.
    pub fn stuff_bits(&self) -> u32 {
        let crc = self.crc15();
        let crc_bits = (0..15).rev().map(move |i| (crc >> i) & 1 == 1);
        let mut stuffed = 0;
        let mut last = None;
        let mut run = 0;
        for bit in self.header_and_data_bits().chain(crc_bits) {
            if Some(bit) == last {
                run += 1;
            } else {
                last = Some(bit);
                run = 1;
            }
            if run == 5 {
                stuffed += 1;
                // The stuff bit has the opposite value and starts a new run.
                last = Some(!bit);
                run = 1;
            }
        }
        stuffed
    }

    /// Bits the frame occupies on the bus, including stuff bits, the CRC delimiter, the ACK
    /// slot and delimiter, the end of frame and the 3-bit interframe space: 47 + 8n + stuffing.
    pub fn bits_on_wire(&self) -> u32 {
        47 + 8 * u32::from(self.len) + self.stuff_bits()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_zero_frame_is_fifty_three_bits() {
        // SOF, id 0, RTR, IDE, r0 and DLC 0 are 19 zeros; their CRC is 0: 34 zero bits, stuffed
        // after every fifth (6 stuff bits), plus 13 fixed-form bits: 34 + 6 + 13 = 53.
        let f = CanFrame::new(0, &[]).unwrap();
        assert_eq!(f.crc15(), 0);
        assert_eq!(f.stuff_bits(), 6);
        assert_eq!(f.bits_on_wire(), 53);
    }

    #[test]
    fn lengths_stay_within_the_classic_bounds() {
        // Unstuffed 47 + 8n; worst case 47 + 8n + floor((34 + 8n - 1) / 4) (Davis et al. 2007).
        let mut seed = 0x1234_5678u32;
        for n in 0..=8usize {
            for _ in 0..500 {
                let mut data = [0u8; 8];
                for b in data.iter_mut().take(n) {
                    seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    *b = (seed >> 24) as u8;
                }
                let id = (seed >> 5) as u16 & 0x7FF;
                let f = CanFrame::new(id, &data[..n]).unwrap();
                let bits = f.bits_on_wire();
                let n = n as u32;
                assert!(bits >= 47 + 8 * n);
                assert!(bits <= 47 + 8 * n + (34 + 8 * n - 1) / 4, "{f:?}: {bits}");
            }
        }
    }

    #[test]
    fn bad_frames_are_rejected() {
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(FrameError::IdTooLarge(0x800))
        );
        assert_eq!(CanFrame::new(1, &[0; 9]), Err(FrameError::TooLong(9)));
    }
}
