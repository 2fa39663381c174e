//! Where a node's DDS traffic goes: the ROS domain and the network interfaces, from the
//! environment, as ROS 2 users set them (`ROS_DOMAIN_ID`) plus Swan's own interface setting.

use std::net::{IpAddr, Ipv4Addr};

/// Environment variable naming the DDS domain (as in ROS 2).
pub const ENV_DOMAIN_ID: &str = "ROS_DOMAIN_ID";
/// Environment variable restricting DDS to some interfaces: names (`lo`, `eth0`) or IPv4
/// addresses, separated by commas or spaces. Unset or empty: every interface.
pub const ENV_INTERFACES: &str = "SWAN_DDS_INTERFACES";
/// ROS 2 Humble's switch for loopback-only traffic; honoured when `SWAN_DDS_INTERFACES` is unset.
pub const ENV_LOCALHOST_ONLY: &str = "ROS_LOCALHOST_ONLY";

/// The highest domain id the RTPS default port mapping allows with a few participants per host
/// (ports stay below 65535); ROS 2 documents the same limit.
pub const MAX_DOMAIN_ID: u16 = 232;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    #[error(
        "{ENV_DOMAIN_ID}=`{value}` is not a domain id: allowed an integer in [0, {MAX_DOMAIN_ID}]"
    )]
    DomainId { value: String },
    #[error(
        "{ENV_INTERFACES}: no network interface named `{name}` (this machine has: {available})"
    )]
    UnknownInterface { name: String, available: String },
    #[error("{ENV_INTERFACES}: interface `{name}` has no IPv4 address (DDS here runs over IPv4)")]
    NoIpv4 { name: String },
    #[error(
        "{ENV_INTERFACES}: `{value}` is an IPv6 address; give an IPv4 address or an interface name"
    )]
    Ipv6 { value: String },
    #[error("{ENV_LOCALHOST_ONLY}=`{value}`: allowed 0 or 1")]
    LocalhostOnly { value: String },
}

/// Which network the participant joins. The default: domain 0, every interface.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DdsConfig {
    pub domain_id: u16,
    /// `None`: every interface. `Some(addrs)`: only interfaces holding these addresses are
    /// used for multicast and announced to peers.
    pub interfaces: Option<Vec<Ipv4Addr>>,
}

/// One network interface as the resolver sees it (name and IPv4 addresses).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Interface {
    pub name: String,
    pub ipv4: Vec<Ipv4Addr>,
}

/// The interfaces of this machine.
pub fn system_interfaces() -> Vec<Interface> {
    netdev::get_interfaces()
        .into_iter()
        .map(|i| Interface {
            ipv4: i.ipv4.iter().map(|n| n.addr()).collect(),
            name: i.name,
        })
        .collect()
}

/// Parses `ROS_DOMAIN_ID` (unset or blank means domain 0, as in ROS 2).
pub fn parse_domain_id(value: Option<&str>) -> Result<u16, ConfigError> {
    let Some(raw) = value.map(str::trim).filter(|v| !v.is_empty()) else {
        return Ok(0);
    };
    match raw.parse::<u16>() {
        Ok(id) if id <= MAX_DOMAIN_ID => Ok(id),
        _ => Err(ConfigError::DomainId {
            value: raw.to_string(),
        }),
    }
}

/// Resolves an interface list (names or IPv4 addresses) against `available`.
/// Returns `None` for a blank list: no restriction.
pub fn parse_interfaces(
    value: Option<&str>,
    available: &[Interface],
) -> Result<Option<Vec<Ipv4Addr>>, ConfigError> {
    let Some(raw) = value.map(str::trim).filter(|v| !v.is_empty()) else {
        return Ok(None);
    };
    let mut out: Vec<Ipv4Addr> = Vec::new();
    for item in raw.split([',', ' ', '\t']).filter(|s| !s.is_empty()) {
        let addrs: Vec<Ipv4Addr> = match item.parse::<IpAddr>() {
            Ok(IpAddr::V4(a)) => vec![a],
            Ok(IpAddr::V6(_)) => {
                return Err(ConfigError::Ipv6 {
                    value: item.to_string(),
                });
            }
            Err(_) => {
                let Some(iface) = available.iter().find(|i| i.name == item) else {
                    let mut names: Vec<&str> = available.iter().map(|i| i.name.as_str()).collect();
                    names.sort_unstable();
                    return Err(ConfigError::UnknownInterface {
                        name: item.to_string(),
                        available: if names.is_empty() {
                            "none".to_string()
                        } else {
                            names.join(", ")
                        },
                    });
                };
                if iface.ipv4.is_empty() {
                    return Err(ConfigError::NoIpv4 {
                        name: item.to_string(),
                    });
                }
                iface.ipv4.clone()
            }
        };
        for a in addrs {
            if !out.contains(&a) {
                out.push(a);
            }
        }
    }
    Ok(Some(out))
}

impl DdsConfig {
    /// Reads the configuration from `lookup` (normally `std::env::var`), resolving interface
    /// names against `available`.
    pub fn from_lookup(
        lookup: impl Fn(&str) -> Option<String>,
        available: &[Interface],
    ) -> Result<Self, ConfigError> {
        let domain_id = parse_domain_id(lookup(ENV_DOMAIN_ID).as_deref())?;
        let mut interfaces = parse_interfaces(lookup(ENV_INTERFACES).as_deref(), available)?;
        if interfaces.is_none() {
            match lookup(ENV_LOCALHOST_ONLY).as_deref().map(str::trim) {
                None | Some("") | Some("0") => {}
                Some("1") => interfaces = Some(vec![Ipv4Addr::LOCALHOST]),
                Some(other) => {
                    return Err(ConfigError::LocalhostOnly {
                        value: other.to_string(),
                    });
                }
            }
        }
        Ok(Self {
            domain_id,
            interfaces,
        })
    }

    /// Reads the process environment.
    pub fn from_env() -> Result<Self, ConfigError> {
        Self::from_lookup(|k| std::env::var(k).ok(), &system_interfaces())
    }

    /// Loopback only on `domain_id`: what tests use.
    pub fn loopback(domain_id: u16) -> Self {
        Self {
            domain_id,
            interfaces: Some(vec![Ipv4Addr::LOCALHOST]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn machine() -> Vec<Interface> {
        vec![
            Interface {
                name: "lo".into(),
                ipv4: vec![Ipv4Addr::LOCALHOST],
            },
            Interface {
                name: "eth0".into(),
                ipv4: vec![Ipv4Addr::new(192, 168, 10, 2)],
            },
            Interface {
                name: "wlan0".into(),
                ipv4: vec![],
            },
        ]
    }

    #[test]
    fn domain_id_defaults_to_zero_and_rejects_out_of_range() {
        assert_eq!(parse_domain_id(None), Ok(0));
        assert_eq!(parse_domain_id(Some("  ")), Ok(0));
        assert_eq!(parse_domain_id(Some("42")), Ok(42));
        assert_eq!(parse_domain_id(Some("232")), Ok(232));
        for bad in ["233", "-1", "x", "1.5", "70000"] {
            let e = parse_domain_id(Some(bad)).expect_err(bad);
            assert!(e.to_string().contains(bad), "{e}");
            assert!(e.to_string().contains("[0, 232]"), "{e}");
        }
    }

    #[test]
    fn interfaces_resolve_names_and_addresses() {
        let m = machine();
        assert_eq!(parse_interfaces(None, &m), Ok(None));
        assert_eq!(
            parse_interfaces(Some("lo"), &m),
            Ok(Some(vec![Ipv4Addr::LOCALHOST]))
        );
        assert_eq!(
            parse_interfaces(Some("eth0, 127.0.0.1 lo"), &m),
            Ok(Some(vec![
                Ipv4Addr::new(192, 168, 10, 2),
                Ipv4Addr::LOCALHOST
            ]))
        );
        // A literal address is taken as given: the robot's address may not be up yet at start.
        assert_eq!(
            parse_interfaces(Some("10.0.0.7"), &m),
            Ok(Some(vec![Ipv4Addr::new(10, 0, 0, 7)]))
        );
    }

    #[test]
    fn interface_errors_name_the_offender() {
        let m = machine();
        let e = parse_interfaces(Some("eth1"), &m).expect_err("unknown");
        assert_eq!(
            e,
            ConfigError::UnknownInterface {
                name: "eth1".into(),
                available: "eth0, lo, wlan0".into()
            }
        );
        assert_eq!(
            parse_interfaces(Some("wlan0"), &m),
            Err(ConfigError::NoIpv4 {
                name: "wlan0".into()
            })
        );
        assert!(matches!(
            parse_interfaces(Some("::1"), &m),
            Err(ConfigError::Ipv6 { .. })
        ));
    }

    #[test]
    fn localhost_only_applies_when_interfaces_unset() {
        let m = machine();
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        let c = DdsConfig::from_lookup(env(&[("ROS_LOCALHOST_ONLY", "1")]), &m).expect("ok");
        assert_eq!(c.interfaces, Some(vec![Ipv4Addr::LOCALHOST]));
        let c = DdsConfig::from_lookup(
            env(&[("ROS_LOCALHOST_ONLY", "1"), ("SWAN_DDS_INTERFACES", "eth0")]),
            &m,
        )
        .expect("ok");
        assert_eq!(c.interfaces, Some(vec![Ipv4Addr::new(192, 168, 10, 2)]));
        let c = DdsConfig::from_lookup(env(&[("ROS_DOMAIN_ID", "7")]), &m).expect("ok");
        assert_eq!(
            c,
            DdsConfig {
                domain_id: 7,
                interfaces: None
            }
        );
        assert!(DdsConfig::from_lookup(env(&[("ROS_LOCALHOST_ONLY", "yes")]), &m).is_err());
    }
}
