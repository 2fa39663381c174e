//! Local costmap, distance field, and the weight policy's two 50x50 observation maps.
