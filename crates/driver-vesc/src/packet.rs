//! The VESC's UART framing: a short packet is `0x02, length (1 byte), payload, CRC
//! (2 bytes, big-endian), 0x03`; a payload of 256 bytes or more goes in a long packet,
//! `0x03, length (2 bytes, big-endian), payload, CRC, 0x03`. The CRC is CRC-16/XMODEM
//! (polynomial 0x1021, initial value 0, no reflection) of the payload alone.

/// The longest payload this driver accepts (the firmware's own buffers are smaller).
pub const MAX_PAYLOAD: usize = 4096;

/// CRC-16/XMODEM of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0;
    for &byte in bytes {
        crc ^= u16::from(byte) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// `payload` framed as one packet.
///
/// # Panics
/// Never for a payload of at most [`MAX_PAYLOAD`] bytes; longer ones are cut there.
pub fn encode(payload: &[u8]) -> Vec<u8> {
    let payload = &payload[..payload.len().min(MAX_PAYLOAD)];
    let mut packet = Vec::with_capacity(payload.len() + 6);
    if payload.len() < 256 {
        packet.push(0x02);
        packet.push(payload.len() as u8);
    } else {
        packet.push(0x03);
        packet.extend_from_slice(&(payload.len() as u16).to_be_bytes());
    }
    packet.extend_from_slice(payload);
    packet.extend_from_slice(&crc16(payload).to_be_bytes());
    packet.push(0x03);
    packet
}

/// What the decoder skipped on its way to a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Skipped {
    /// Bytes that were not the start of a packet.
    pub noise_bytes: u64,
    /// Packets dropped for a wrong CRC or end byte.
    pub bad_packets: u64,
}

/// Packets out of a byte stream: bytes go in as they arrive ([`Decoder::push`]), whole
/// payloads come out ([`Decoder::next_payload`]). Noise and broken packets are skipped
/// and counted, so that the stream resynchronizes on the next start byte.
#[derive(Debug, Default)]
pub struct Decoder {
    buffer: Vec<u8>,
    skipped: Skipped,
}

impl Decoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buffer.extend_from_slice(bytes);
    }

    /// What was skipped so far.
    pub fn skipped(&self) -> Skipped {
        self.skipped
    }

    /// The next whole payload, if the bytes so far hold one.
    ///
    /// A start byte inside noise or inside a broken packet can announce a length that
    /// never comes; so a candidate still waiting for its bytes does not hide a whole,
    /// valid packet that starts after it: the first valid packet in the buffer wins, and
    /// everything before it is skipped.
    pub fn next_payload(&mut self) -> Option<Vec<u8>> {
        let mut first_waiting = None;
        for start in 0..self.buffer.len() {
            match self.packet_at(start) {
                Candidate::Valid { header, length } => {
                    let bad_before = (0..start).filter(|&k| self.is_start(k)).count() as u64;
                    self.skipped.bad_packets += bad_before;
                    self.skipped.noise_bytes += start as u64 - bad_before;
                    let payload = self.buffer[start + header..start + header + length].to_vec();
                    self.buffer.drain(..start + header + length + 3);
                    return Some(payload);
                }
                Candidate::Waiting => {
                    first_waiting.get_or_insert(start);
                }
                Candidate::Invalid => {}
            }
        }
        // Nothing whole yet: what lies before the first candidate still waiting is
        // noise or broken for good.
        let keep_from = first_waiting.unwrap_or(self.buffer.len());
        let bad = (0..keep_from).filter(|&k| self.is_start(k)).count() as u64;
        self.skipped.bad_packets += bad;
        self.skipped.noise_bytes += keep_from as u64 - bad;
        self.buffer.drain(..keep_from);
        // A stream of start bytes announcing long packets cannot grow it without end.
        if self.buffer.len() > 2 * (MAX_PAYLOAD + 6) {
            let excess = self.buffer.len() - (MAX_PAYLOAD + 6);
            self.skipped.noise_bytes += excess as u64;
            self.buffer.drain(..excess);
        }
        None
    }

    fn is_start(&self, at: usize) -> bool {
        matches!(self.buffer.get(at), Some(0x02 | 0x03))
    }

    /// What the bytes from `start` are.
    fn packet_at(&self, start: usize) -> Candidate {
        let b = &self.buffer[start..];
        let (header, length) = match b.first() {
            Some(0x02) => match b.get(1) {
                Some(&n) => (2, usize::from(n)),
                None => return Candidate::Waiting,
            },
            Some(0x03) => match (b.get(1), b.get(2)) {
                (Some(&high), Some(&low)) => (3, usize::from(u16::from_be_bytes([high, low]))),
                _ => return Candidate::Waiting,
            },
            _ => return Candidate::Invalid,
        };
        // A long packet is used only for 256 bytes or more.
        if length == 0 || length > MAX_PAYLOAD || (header == 3 && length < 256) {
            return Candidate::Invalid;
        }
        if b.len() < header + length + 3 {
            return Candidate::Waiting;
        }
        let payload = &b[header..header + length];
        let crc = u16::from_be_bytes([b[header + length], b[header + length + 1]]);
        if crc == crc16(payload) && b[header + length + 2] == 0x03 {
            Candidate::Valid { header, length }
        } else {
            Candidate::Invalid
        }
    }
}

/// The bytes from one position of the buffer.
enum Candidate {
    /// A whole packet with a good CRC and end byte.
    Valid { header: usize, length: usize },
    /// The start of a packet whose bytes have not all come.
    Waiting,
    /// Not a packet.
    Invalid,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_crc_is_crc16_xmodem() {
        // The catalogued check value of CRC-16/XMODEM, over the ASCII digits 1 to 9.
        assert_eq!(crc16(b"123456789"), 0x31C3);
        assert_eq!(crc16(&[]), 0);
    }

    #[test]
    fn a_short_packet_is_laid_out_as_the_firmware_expects() {
        // COMM_GET_VALUES: one byte of payload, 4.
        let crc = crc16(&[4]).to_be_bytes();
        assert_eq!(encode(&[4]), vec![0x02, 0x01, 0x04, crc[0], crc[1], 0x03]);
    }

    #[test]
    fn packets_come_back_out_of_a_noisy_split_stream() {
        let short = vec![5, 0, 0, 0x27, 0x10];
        let long: Vec<u8> = (0..300).map(|i| (i % 251) as u8).collect();
        let mut stream = vec![0xff, 0x00, 0x02]; // noise, and a start byte with no packet
        stream.extend(encode(&short));
        let mut broken = encode(&[4]);
        let n = broken.len();
        broken[n - 2] ^= 0xff; // a wrong CRC
        stream.extend(broken);
        stream.extend(encode(&long));
        let mut decoder = Decoder::new();
        let mut payloads = Vec::new();
        for chunk in stream.chunks(7) {
            decoder.push(chunk);
            while let Some(p) = decoder.next_payload() {
                payloads.push(p);
            }
        }
        assert_eq!(payloads, vec![short, long]);
        let skipped = decoder.skipped();
        assert!(skipped.bad_packets >= 1, "{skipped:?}");
        assert!(skipped.noise_bytes >= 2, "{skipped:?}");
    }
}
