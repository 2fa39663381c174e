//! A tf listener: follows `/tf` and `/tf_static` into a [`TfTree`] that node loops query.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use swan_common::{Pose2, TfError, TfTree, Time};
use swan_msgs::tf2_msgs::TFMessage;

use crate::{Node, Qos, RosError};
use swan_msgs::convert;

/// The transforms received so far. Cheap to clone (shared), safe to query from any task.
#[derive(Debug, Clone)]
pub struct TfListener {
    tree: Arc<Mutex<TfTree>>,
    tasks: Arc<Vec<tokio::task::JoinHandle<()>>>,
}

impl Drop for TfListener {
    fn drop(&mut self) {
        // The last handle stops the readers.
        if Arc::strong_count(&self.tasks) == 1 {
            for t in self.tasks.iter() {
                t.abort();
            }
        }
    }
}

impl TfListener {
    /// Subscribes `/tf` (reliable, deep) and `/tf_static` (latched) of `node`, keeping
    /// `history_s` of dynamic transforms. Must run inside the node's tokio runtime.
    pub fn new(node: &Node, history_s: f64) -> Result<Self, RosError> {
        let tree = Arc::new(Mutex::new(TfTree::new(history_s, 0.1)));
        let dynamic = node.subscription::<TFMessage>("/tf", Qos::reliable().with_depth(100))?;
        // A latched reader with history: every static publisher's transforms, not just the last.
        let statics =
            node.subscription::<TFMessage>("/tf_static", Qos::latched().with_depth(100))?;
        let mut tasks = Vec::new();
        for (sub, is_static) in [(dynamic, false), (statics, true)] {
            let tree = tree.clone();
            tasks.push(tokio::spawn(async move {
                loop {
                    match sub.recv().await {
                        Ok(r) => insert(&tree, &r.msg, is_static),
                        Err(e) => {
                            log::warn!("{e}");
                            tokio::time::sleep(Duration::from_millis(10)).await;
                        }
                    }
                }
            }));
        }
        Ok(Self {
            tree,
            tasks: Arc::new(tasks),
        })
    }

    fn lock(&self) -> MutexGuard<'_, TfTree> {
        // A panic while holding the lock cannot leave the tree half-written (inserts are whole).
        self.tree.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// `target_T_source` at time `t` (see [`TfTree::lookup`]).
    pub fn lookup(&self, target: &str, source: &str, t: Time) -> Result<Pose2, TfError> {
        self.lock().lookup(target, source, t)
    }

    pub fn has_frame(&self, frame: &str) -> bool {
        self.lock().has_frame(frame)
    }
}

impl swan_common::Transforms for TfListener {
    fn lookup(&self, target: &str, source: &str, t: Time) -> Result<Pose2, TfError> {
        TfListener::lookup(self, target, source, t)
    }
}

fn insert(tree: &Mutex<TfTree>, msg: &TFMessage, is_static: bool) {
    let mut tree = tree.lock().unwrap_or_else(|e| e.into_inner());
    for t in &msg.transforms {
        let result = convert::transform_from_msg(t)
            .map_err(|e| e.to_string())
            .and_then(|(parent, child, pose)| {
                tree.insert(
                    &parent,
                    &child,
                    convert::time_from_msg(&t.header.stamp),
                    pose,
                    is_static,
                )
                .map_err(|e| e.to_string())
            });
        if let Err(e) = result {
            log::warn!("ignored a transform: {e}");
        }
    }
}
