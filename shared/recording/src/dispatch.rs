//! Decoding a recorded payload when only its type name is known (CSV export, info).

use mb2c_codec::CodecError;
use mb2c_msgs::*;

use crate::reader::{RawMessage, decode_recorded};

/// Calls `$f::<M>()` for the message type whose `TYPE_NAME` is `$name`, or evaluates `$none`.
macro_rules! with_message_type {
    ($name:expr, $f:ident, $none:expr) => {
        match $name {
            n if n == BuildingInfo::TYPE_NAME => $f::<BuildingInfo>(),
            n if n == Observation::TYPE_NAME => $f::<Observation>(),
            n if n == Forecast::TYPE_NAME => $f::<Forecast>(),
            n if n == Action::TYPE_NAME => $f::<Action>(),
            n if n == EpisodeEvent::TYPE_NAME => $f::<EpisodeEvent>(),
            n if n == Plan::TYPE_NAME => $f::<Plan>(),
            n if n == EnsembleWeights::TYPE_NAME => $f::<EnsembleWeights>(),
            n if n == Prediction::TYPE_NAME => $f::<Prediction>(),
            n if n == ModelUpdate::TYPE_NAME => $f::<ModelUpdate>(),
            _ => $none,
        }
    };
}

/// Decodes `message` as the message type its channel names (in the channel's schema version)
/// and returns its JSON form. `None` if the type is not an mb2c message type.
pub fn decode_json(message: &RawMessage) -> Option<Result<serde_json::Value, CodecError>> {
    fn one<M: Message>(version: Option<u16>, bytes: &[u8]) -> Result<serde_json::Value, CodecError> {
        let message: M = decode_recorded(version, bytes)?;
        // Serialising plain data structs to a JSON value cannot fail (no maps with non-string keys).
        Ok(serde_json::to_value(&message).unwrap_or(serde_json::Value::Null))
    }
    fn select<M: Message>() -> fn(Option<u16>, &[u8]) -> Result<serde_json::Value, CodecError> {
        one::<M>
    }
    let f = with_message_type!(message.type_name(), select, return None);
    Some(f(message.schema_version(), &message.data))
}

/// Decodes `message` as the message type its channel names and returns its stamp.
pub fn decode_stamp(message: &RawMessage) -> Option<Result<Stamp, CodecError>> {
    fn one<M: Message>(version: Option<u16>, bytes: &[u8]) -> Result<Stamp, CodecError> {
        let message: M = decode_recorded(version, bytes)?;
        Ok(message.stamp().clone())
    }
    fn select<M: Message>() -> fn(Option<u16>, &[u8]) -> Result<Stamp, CodecError> {
        one::<M>
    }
    let f = with_message_type!(message.type_name(), select, return None);
    Some(f(message.schema_version(), &message.data))
}
