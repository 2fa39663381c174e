//! When to make a DDS endpoint anew: when its peers come back after DDS had forgotten them.
//!
//! After a link loss longer than the DDS participant lease (rustdds: 50 s) both sides forget
//! each other's participants. On rediscovery rustdds puts the remote endpoints it knew back
//! into its discovery database, but does not match them to the local endpoints again, and the
//! SEDP samples that would re-announce them can be taken as already seen (measured in
//! `nodes/swan/tests/two_computers.rs`: the Orin's weights writer never sent to the NUC's
//! readers again, while both databases listed the other side's endpoint). A local endpoint
//! created afresh is matched against everything in the database, so an endpoint whose peers
//! all disappeared from the database and came back is made anew at that moment.

/// Watches how many peers the discovery database lists for one endpoint.
#[derive(Debug, Clone)]
pub struct Rematch {
    enabled: bool,
    had_peers: bool,
    lost: bool,
}

impl Rematch {
    pub fn new(enabled: bool) -> Self {
        Self {
            enabled,
            had_peers: false,
            lost: false,
        }
    }

    /// Whether to make the endpoint anew now, given how many peers the database lists for it:
    /// true once when peers are listed again after all of them had gone (never for the first
    /// peers: ordinary discovery matches those).
    pub fn due(&mut self, listed: usize) -> bool {
        if !self.enabled {
            return false;
        }
        if listed == 0 {
            self.lost |= self.had_peers;
            return false;
        }
        self.had_peers = true;
        std::mem::take(&mut self.lost)
    }
}

/// An endpoint whose peers the discovery database lists: the matched writers of a
/// subscription, the matched readers of a publisher.
pub trait Peers {
    fn peers(&self) -> usize;
}

impl<M: swan_msgs::RosMessage> Peers for crate::Subscription<M> {
    fn peers(&self) -> usize {
        self.publisher_count()
    }
}

impl<M: swan_msgs::RosMessage> Peers for crate::Publisher<M> {
    fn peers(&self) -> usize {
        self.subscription_count()
    }
}

/// Makes `endpoint` anew with `make` when `watch` says so for the peers it lists now, logging
/// what happened (`what` names the endpoint, e.g. "the /odom subscription").
pub fn renew<T: Peers, E: std::fmt::Display>(
    watch: &mut Rematch,
    what: &str,
    endpoint: &mut T,
    make: impl FnOnce() -> Result<T, E>,
) -> bool {
    if !watch.due(endpoint.peers()) {
        return false;
    }
    match make() {
        Ok(fresh) => {
            log::info!("{what}: its peers are back after DDS had lost them: made anew");
            *endpoint = fresh;
            true
        }
        Err(e) => {
            log::warn!("{what}: could not make it anew after DDS rediscovery: {e}");
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renews_once_when_lost_peers_come_back() {
        let mut r = Rematch::new(true);
        assert!(!r.due(0), "nothing yet");
        assert!(!r.due(1), "first peers: ordinary discovery");
        assert!(!r.due(2));
        assert!(!r.due(0), "all gone (the lease ran out)");
        assert!(!r.due(0));
        assert!(r.due(1), "back: renew");
        assert!(!r.due(1), "once");
        assert!(!r.due(0));
        assert!(r.due(3), "every return");
        let mut off = Rematch::new(false);
        assert!(!off.due(1));
        assert!(!off.due(0));
        assert!(!off.due(1), "disabled");
    }

    /// An endpoint standing in for a DDS one: which one it is, and how many peers it lists.
    #[derive(Debug, PartialEq)]
    struct Fake {
        id: u32,
        peers: usize,
    }

    impl Peers for Fake {
        fn peers(&self) -> usize {
            self.peers
        }
    }

    #[test]
    fn renew_replaces_the_endpoint_only_when_due_and_made() {
        let mut watch = Rematch::new(true);
        let mut endpoint = Fake { id: 1, peers: 1 };
        let ok = || Ok::<_, String>(Fake { id: 2, peers: 1 });
        assert!(!renew(&mut watch, "e", &mut endpoint, ok));
        endpoint.peers = 0;
        assert!(!renew(&mut watch, "e", &mut endpoint, ok));
        endpoint.peers = 1;
        assert!(!renew(&mut watch, "e", &mut endpoint, || Err(
            "no".to_string()
        )));
        assert_eq!(endpoint.id, 1, "a failed make keeps the old endpoint");
        endpoint.peers = 0;
        assert!(!renew(&mut watch, "e", &mut endpoint, ok));
        endpoint.peers = 1;
        assert!(renew(&mut watch, "e", &mut endpoint, ok));
        assert_eq!(endpoint, Fake { id: 2, peers: 1 });
    }
}
