//! `tf2_msgs`: the message of `/tf` and `/tf_static`.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;

/// `tf2_msgs/TFMessage`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct TFMessage {
    #[cfg_attr(
        test,
        proptest(
            strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<TransformStamped>())"
        )
    )]
    pub transforms: Vec<TransformStamped>,
}

crate::ros_message!(TFMessage, "tf2_msgs", "TFMessage");
