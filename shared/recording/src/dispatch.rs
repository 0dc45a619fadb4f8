//! Decoding a recorded payload when only its type name is known (CSV export, info).

use mb2c_codec::CodecError;
use mb2c_msgs::*;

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

/// Decodes `bytes` as the message type named `type_name` and returns its JSON form. `None` if
/// the type is not an mb2c message type.
pub fn decode_json(type_name: &str, bytes: &[u8]) -> Option<Result<serde_json::Value, CodecError>> {
    fn one<M: Message>(bytes: &[u8]) -> Result<serde_json::Value, CodecError> {
        let message: M = mb2c_codec::decode(bytes)?;
        // Serialising plain data structs to a JSON value cannot fail (no maps with non-string keys).
        Ok(serde_json::to_value(&message).unwrap_or(serde_json::Value::Null))
    }
    fn select<M: Message>() -> fn(&[u8]) -> Result<serde_json::Value, CodecError> {
        one::<M>
    }
    let f = with_message_type!(type_name, select, return None);
    Some(f(bytes))
}

/// Decodes `bytes` as the message type named `type_name` and returns its stamp.
pub fn decode_stamp(type_name: &str, bytes: &[u8]) -> Option<Result<Stamp, CodecError>> {
    fn one<M: Message>(bytes: &[u8]) -> Result<Stamp, CodecError> {
        let message: M = mb2c_codec::decode(bytes)?;
        Ok(message.stamp().clone())
    }
    fn select<M: Message>() -> fn(&[u8]) -> Result<Stamp, CodecError> {
        one::<M>
    }
    let f = with_message_type!(type_name, select, return None);
    Some(f(bytes))
}
