//! Typed subscribers over a real router: a payload that is not the expected message is
//! counted and skipped, never the end of the stream.

use std::time::Duration;

use umr_bus::{CongestionControl, Router, RouterConfig};

async fn within<T>(what: &str, f: impl std::future::Future<Output = T>) -> T {
    tokio::time::timeout(Duration::from_secs(10), f)
        .await
        .unwrap_or_else(|_| panic!("timed out waiting for {what}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn typed_subscribers_skip_and_count_malformed_payloads() {
    let router = Router::bind("127.0.0.1:0", RouterConfig::default())
        .await
        .unwrap()
        .spawn()
        .unwrap();
    let addr = router.local_addr().to_string();
    let a = umr_bus::open(umr_bus::Config::connect(&addr).name("a"))
        .await
        .unwrap();
    let sub = umr_runtime::typed::subscribe::<serde_json::Value>(&a, "typed/x")
        .await
        .unwrap();
    within("typed route", async {
        loop {
            a.put("typed/x", "not json").await.unwrap();
            if sub.malformed() > 0 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
            // Drain whatever decoded, if anything did.
            let _ = tokio::time::timeout(Duration::from_millis(1), sub.recv_async()).await;
        }
    })
    .await;
    umr_runtime::typed::put_msg(
        &a,
        "typed/x",
        &serde_json::json!({"ok": 1}),
        CongestionControl::Block,
    )
    .await
    .unwrap();
    let got = within("typed sample", sub.recv_async()).await.unwrap();
    assert_eq!(got.msg["ok"], 1);
    assert_eq!(got.key.as_str(), "typed/x");
    assert!(sub.malformed() >= 1);
}
