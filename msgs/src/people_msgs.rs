//! `people_msgs` (the wg-perception package, ROS 2 port): tracked people.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::Point;
use crate::std_msgs::Header;

/// `people_msgs/Person`: one tracked person, in the enclosing [`People`]'s frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Person {
    /// Track identifier.
    pub name: String,
    /// Position, m.
    pub position: Point,
    /// Velocity, m/s.
    pub velocity: Point,
    /// Confidence in `[0, 1]`.
    pub reliability: f64,
    /// Keys of free-form tags, parallel to `tags`.
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<String>())")
    )]
    pub tagnames: Vec<String>,
    /// Values of the tags named in `tagnames`.
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<String>())")
    )]
    pub tags: Vec<String>,
}

/// `people_msgs/People`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct People {
    pub header: Header,
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<Person>())")
    )]
    pub people: Vec<Person>,
}

crate::ros_message!(Person, "people_msgs", "Person");
crate::ros_message!(People, "people_msgs", "People");
