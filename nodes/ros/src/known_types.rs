//! The message types Swan's tools handle by name (`swan-bag record`/`play`, `swan_echo`): one
//! list, so the tools cannot drift apart.

/// Calls `$callback! { Type => "pkg/Type", ... }` with every message type the tools know by
/// name (the short `pkg/Type` form; callers accept `pkg/msg/Type` too).
#[macro_export]
macro_rules! for_known_types {
    ($callback:ident) => {
        $callback! {
            ::swan_msgs::sensor_msgs::LaserScan => "sensor_msgs/LaserScan",
            ::swan_msgs::swan_msgs::PlannerWeights => "swan_msgs/PlannerWeights",
            ::swan_msgs::swan_msgs::PolyTrajectory => "swan_msgs/PolyTrajectory",
            ::swan_msgs::swan_msgs::PlannerStatus => "swan_msgs/PlannerStatus",
            ::swan_msgs::swan_msgs::EpisodeEvent => "swan_msgs/EpisodeEvent",
            ::swan_msgs::rosgraph_msgs::Clock => "rosgraph_msgs/Clock",
            ::swan_msgs::geometry_msgs::Twist => "geometry_msgs/Twist",
            ::swan_msgs::geometry_msgs::TwistStamped => "geometry_msgs/TwistStamped",
            ::swan_msgs::geometry_msgs::PoseStamped => "geometry_msgs/PoseStamped",
            ::swan_msgs::nav_msgs::Odometry => "nav_msgs/Odometry",
            ::swan_msgs::nav_msgs::Path => "nav_msgs/Path",
            ::swan_msgs::nav_msgs::OccupancyGrid => "nav_msgs/OccupancyGrid",
            ::swan_msgs::tf2_msgs::TFMessage => "tf2_msgs/TFMessage",
            ::swan_msgs::people_msgs::People => "people_msgs/People",
            ::swan_msgs::visualization_msgs::MarkerArray => "visualization_msgs/MarkerArray",
        }
    };
}

macro_rules! names_and_types {
    ($($ty:ty => $name:literal,)*) => {
        /// The known types' short names, in the list's order.
        pub const KNOWN_TYPES: &[&str] = &[$($name),*];

        #[cfg(test)]
        fn full_names() -> Vec<(&'static str, String)> {
            use swan_msgs::RosMessage as _;
            vec![$(($name, <$ty>::type_name())),*]
        }
    };
}

for_known_types!(names_and_types);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_name_is_its_types_name() {
        for (short, full) in full_names() {
            assert_eq!(full.replace("/msg/", "/"), short);
        }
        let mut unique = KNOWN_TYPES.to_vec();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), KNOWN_TYPES.len());
    }
}
