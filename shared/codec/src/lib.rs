//! The one codec of mb2c: bincode 2.0.1 (serde path, `config::standard()`: little-endian, varint
//! integers) behind [`encode`], [`encode_into_slice`], [`encode_into_uninit_slice`],
//! [`encoded_size`] and [`decode`].
//!
//! Nothing else in the workspace names bincode. The bus writes [`CODEC_ID`] into every service's
//! attributes and the recorder into every MCAP channel's metadata, so that a switch of codec (for
//! example to the wire-compatible `cu-bincode` fork) stays a change of this crate, and old
//! recordings say how to read them.
//!
//! Decoding is strict: the whole input must be consumed ([`CodecError::TrailingBytes`]), and a
//! decode-side size limit of [`DECODE_LIMIT_BYTES`] stops a corrupted length prefix from asking for
//! an absurd allocation (bincode otherwise trusts lengths). The limit does not change the wire
//! format: encoding uses plain `standard()`.

use bincode::config::{self, Configuration, Limit};
use bincode::error::{DecodeError, EncodeError};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::mem::MaybeUninit;

/// Names the codec and its configuration; stored beside every payload (service attribute, MCAP
/// channel metadata). Change it whenever the bytes a value encodes to could change.
pub const CODEC_ID: &str = "bincode-2.0.1-standard";

/// Upper bound on what one decoded value may claim (bytes of containers). Large enough for the
/// biggest message (a model file of a few MB) with a wide margin; small enough that a corrupted
/// length never aborts the process on allocation.
pub const DECODE_LIMIT_BYTES: usize = 1 << 30;

const ENCODE_CONFIG: Configuration = config::standard();
const DECODE_CONFIG: Configuration<config::LittleEndian, config::Varint, Limit<DECODE_LIMIT_BYTES>> =
    config::standard().with_limit::<DECODE_LIMIT_BYTES>();

/// What went wrong, and for which Rust type.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    #[error("cannot encode {type_name} with {CODEC_ID}: {source}")]
    Encode {
        type_name: &'static str,
        #[source]
        source: EncodeError,
    },
    #[error("cannot encode {type_name} into a buffer of {available} bytes: it needs {needed} bytes")]
    BufferTooSmall { type_name: &'static str, needed: usize, available: usize },
    #[error("cannot decode {type_name} from {len} bytes with {CODEC_ID}: {source}")]
    Decode {
        type_name: &'static str,
        len: usize,
        #[source]
        source: DecodeError,
    },
    #[error("decoding {type_name} used {used} of {len} bytes: {} trailing bytes (wrong type or corrupted payload)", len - used)]
    TrailingBytes { type_name: &'static str, used: usize, len: usize },
}

pub type Result<T, E = CodecError> = std::result::Result<T, E>;

/// Encodes `value` into a new vector (for cold paths; the bus encodes straight into shared memory).
pub fn encode<T: Serialize + ?Sized>(value: &T) -> Result<Vec<u8>> {
    bincode::serde::encode_to_vec(value, ENCODE_CONFIG)
        .map_err(|source| CodecError::Encode { type_name: std::any::type_name::<T>(), source })
}

/// Number of bytes `value` encodes to, computed without allocating.
pub fn encoded_size<T: Serialize + ?Sized>(value: &T) -> Result<usize> {
    let mut size = bincode::enc::write::SizeWriter::default();
    bincode::serde::encode_into_writer(value, &mut size, ENCODE_CONFIG)
        .map_err(|source| CodecError::Encode { type_name: std::any::type_name::<T>(), source })?;
    Ok(size.bytes_written)
}

/// Encodes `value` into `out` and returns the number of bytes written. `out` may be larger than
/// needed; use [`encoded_size`] first to size it exactly.
pub fn encode_into_slice<T: Serialize + ?Sized>(value: &T, out: &mut [u8]) -> Result<usize> {
    match bincode::serde::encode_into_slice(value, &mut *out, ENCODE_CONFIG) {
        Ok(written) => Ok(written),
        Err(EncodeError::UnexpectedEnd) => Err(CodecError::BufferTooSmall {
            type_name: std::any::type_name::<T>(),
            needed: encoded_size(value)?,
            available: out.len(),
        }),
        Err(source) => Err(CodecError::Encode { type_name: std::any::type_name::<T>(), source }),
    }
}

/// Encodes `value` into uninitialised memory (a freshly loaned shared-memory slice) and returns
/// the number of bytes written; exactly those leading bytes are initialised afterwards. Saves
/// zeroing the buffer first.
pub fn encode_into_uninit_slice<T: Serialize + ?Sized>(value: &T, out: &mut [MaybeUninit<u8>]) -> Result<usize> {
    let available = out.len();
    let mut writer = UninitSliceWriter { out, written: 0 };
    match bincode::serde::encode_into_writer(value, &mut writer, ENCODE_CONFIG) {
        Ok(()) => Ok(writer.written),
        Err(EncodeError::UnexpectedEnd) => Err(CodecError::BufferTooSmall {
            type_name: std::any::type_name::<T>(),
            needed: encoded_size(value)?,
            available,
        }),
        Err(source) => Err(CodecError::Encode { type_name: std::any::type_name::<T>(), source }),
    }
}

struct UninitSliceWriter<'a> {
    out: &'a mut [MaybeUninit<u8>],
    written: usize,
}

impl bincode::enc::write::Writer for UninitSliceWriter<'_> {
    #[inline(always)]
    fn write(&mut self, bytes: &[u8]) -> std::result::Result<(), EncodeError> {
        let end = self.written + bytes.len();
        let Some(dst) = self.out.get_mut(self.written..end) else {
            return Err(EncodeError::UnexpectedEnd);
        };
        for (d, &b) in dst.iter_mut().zip(bytes) {
            d.write(b);
        }
        self.written = end;
        Ok(())
    }
}

/// Decodes a `T` that must fill `bytes` exactly.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T> {
    let type_name = std::any::type_name::<T>();
    let (value, used) = bincode::serde::decode_from_slice::<T, _>(bytes, DECODE_CONFIG)
        .map_err(|source| CodecError::Decode { type_name, len: bytes.len(), source })?;
    if used != bytes.len() {
        return Err(CodecError::TrailingBytes { type_name, used, len: bytes.len() });
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mb2c_msgs::*;

    fn stamp(step: u64) -> Stamp {
        Stamp { run_id: "run-42".into(), step, sim_time_s: step * 900 }
    }

    fn observation(zones: usize) -> Observation {
        Observation {
            stamp: stamp(7),
            zones: (0..zones)
                .map(|z| ZoneState {
                    air_temperature_c: 21.0 + z as f64 * 0.1,
                    relative_humidity_pct: 40.5,
                    pmv: -0.3,
                    heating_kwh: 0.25,
                    cooling_kwh: 0.0,
                })
                .collect(),
            environment: EnvironmentStep {
                environment: Environment {
                    outdoor_temperature_c: -3.5,
                    outdoor_relative_humidity_pct: 80.0,
                    diffuse_solar_w_m2: 55.0,
                    direct_solar_w_m2: 120.0,
                    solar_altitude_deg: 12.5,
                    wind_speed_m_s: 4.1,
                    wind_direction_deg: 270.0,
                },
                occupied: (0..zones).map(|z| z.is_multiple_of(2)).collect(),
            },
            occupants: vec![3.0; zones],
            hvac_electricity_kwh: 1.75,
            applied: Setpoints::uniform(zones, 21.1, 23.3),
            fallback: true,
        }
    }

    fn round_trip<T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug>(value: &T) {
        let bytes = encode(value).unwrap();
        assert_eq!(encoded_size(value).unwrap(), bytes.len());
        let mut exact = vec![0u8; bytes.len()];
        assert_eq!(encode_into_slice(value, &mut exact).unwrap(), bytes.len());
        assert_eq!(exact, bytes);
        let mut uninit = vec![MaybeUninit::<u8>::uninit(); bytes.len() + 3];
        let written = encode_into_uninit_slice(value, &mut uninit).unwrap();
        assert_eq!(written, bytes.len());
        let initialised: Vec<u8> = uninit[..written].iter().map(|b| unsafe { b.assume_init() }).collect();
        assert_eq!(initialised, bytes);
        let back: T = decode(&bytes).unwrap();
        assert_eq!(&back, value);
    }

    #[test]
    fn message_types_round_trip() {
        round_trip(&observation(5));
        round_trip(&observation(0));
        round_trip(&Action {
            stamp: stamp(3),
            setpoints: Setpoints::uniform(5, 20.0, 24.0),
            controller: "mppi".into(),
        });
        round_trip(&Forecast { stamp: stamp(1), steps: vec![observation(5).environment; 20] });
        round_trip(&EpisodeEvent {
            stamp: stamp(96),
            kind: EpisodeEventKind::End,
            kpis: Some(EpisodeKpis { steps: 96, zones: vec![ZoneKpis::default(); 5], ..Default::default() }),
            reason: None,
        });
        round_trip(&EpisodeEvent {
            stamp: stamp(5),
            kind: EpisodeEventKind::Aborted,
            kpis: None,
            reason: Some("planner died".into()),
        });
        round_trip(&ModelUpdate {
            stamp: stamp(0),
            retraining: 2,
            apply_step: 200,
            version: 3,
            parent_version: 2,
            rejected: None,
            metrics: vec![("val_mse".into(), 0.0125)],
            model_file: (0..10_000u32).map(|i| (i % 251) as u8).collect(),
        });
        round_trip(&BuildingInfo {
            stamp: stamp(0),
            backend: "embedded".into(),
            building: "5ZoneAutoDXVAV".into(),
            weather: "Pittsburgh".into(),
            zones: vec![
                ZoneInfo {
                    name: "SPACE1-1".into(),
                    floor_area_m2: 99.16,
                    volume_m3: 239.2,
                    design_occupants: 11.0
                };
                5
            ],
            bounds: SetpointBounds::default(),
            step_seconds: 900,
            episode_steps: 96,
            start_year: 2024,
            start_month: 1,
            start_day: 8,
        });
    }

    #[test]
    fn standard_config_wire_format_is_stable() {
        // Varint integers, length-prefixed strings, little-endian f64: pins what CODEC_ID promises.
        let bytes = encode(&stamp(300)).unwrap();
        let mut expected = vec![6u8];
        expected.extend_from_slice(b"run-42");
        expected.extend_from_slice(&[251, 0x2c, 0x01]); // 300 as u16 varint
        expected.extend_from_slice(&[252, 0xb0, 0x1e, 0x04, 0x00]); // 270000 as u32 varint
        assert_eq!(bytes, expected);
        assert_eq!(encode(&1.5f64).unwrap(), 1.5f64.to_le_bytes());
    }

    #[test]
    fn trailing_bytes_are_rejected_with_the_type_name() {
        let mut bytes = encode(&observation(2)).unwrap();
        bytes.extend_from_slice(&[0, 0, 0]);
        let err = decode::<Observation>(&bytes).unwrap_err();
        assert!(matches!(err, CodecError::TrailingBytes { used, len, .. } if len == used + 3), "{err}");
        let text = err.to_string();
        assert!(text.contains("mb2c_msgs::Observation") && text.contains("3 trailing bytes"), "{text}");
    }

    #[test]
    fn truncated_and_garbage_inputs_are_errors() {
        let bytes = encode(&observation(5)).unwrap();
        for cut in [0, 1, bytes.len() / 2, bytes.len() - 1] {
            let err = decode::<Observation>(&bytes[..cut]).unwrap_err();
            assert!(matches!(err, CodecError::Decode { .. }), "cut {cut}: {err}");
            assert!(err.to_string().contains("mb2c_msgs::Observation"));
        }
        // A length prefix claiming ~2^60 bytes must fail cleanly instead of allocating.
        let mut huge = vec![6u8];
        huge.extend_from_slice(b"run-42");
        huge.push(253);
        huge.extend_from_slice(&(1u64 << 60).to_le_bytes());
        assert!(matches!(decode::<ModelUpdate>(&huge), Err(CodecError::Decode { .. })));
        let mut bad_string = vec![2u8, 0xff, 0xfe];
        bad_string.extend_from_slice(&[0, 0]);
        assert!(decode::<Stamp>(&bad_string).is_err());
    }

    #[test]
    fn small_buffer_reports_needed_size() {
        let obs = observation(5);
        let needed = encoded_size(&obs).unwrap();
        let mut small = vec![0u8; needed - 1];
        match encode_into_slice(&obs, &mut small) {
            Err(CodecError::BufferTooSmall { needed: n, available, .. }) => {
                assert_eq!((n, available), (needed, needed - 1));
            }
            other => panic!("expected BufferTooSmall, got {other:?}"),
        }
        let mut small_uninit = vec![MaybeUninit::<u8>::uninit(); needed / 2];
        assert!(matches!(
            encode_into_uninit_slice(&obs, &mut small_uninit),
            Err(CodecError::BufferTooSmall { available, .. }) if available == needed / 2
        ));
        let mut larger = vec![0u8; needed + 10];
        assert_eq!(encode_into_slice(&obs, &mut larger).unwrap(), needed);
    }
}
