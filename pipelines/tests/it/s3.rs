//! A dataset in a bucket: publish to `s3://…` on a local S3-compatible server (moto, from the analysts' venv)
//! on 127.0.0.1, publish again (nothing new), and pylance opens it with the same endpoint.

use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::{Models, add_part, analyst_check, analyst_python, photo_entries, pipeline_bin};

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn start_moto() -> (Server, String) {
    let port = free_port();
    let child = Command::new(analyst_python())
        .args(["-m", "moto.server", "-H", "127.0.0.1", "-p", &port.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let server = Server(child);
    let t0 = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(t0.elapsed() < Duration::from_secs(60), "moto did not start on 127.0.0.1:{port}");
        std::thread::sleep(Duration::from_millis(200));
    }
    (server, format!("http://127.0.0.1:{port}"))
}

const CREDS: [(&str, &str); 3] =
    [("AWS_ACCESS_KEY_ID", "raap-test"), ("AWS_SECRET_ACCESS_KEY", "raap-test"), ("AWS_REGION", "us-east-1")];

#[test]
fn publish_to_a_bucket_and_open_it_from_pylance() {
    let models = Models::load();
    let tmp = tempfile::tempdir().unwrap();
    let memory = tmp.path().join("memory");
    add_part(&models, &memory, &photo_entries(&models, 0..3));
    let (_server, endpoint) = start_moto();
    let mk = Command::new(analyst_python())
        .args([
            "-c",
            &format!("import boto3; boto3.client('s3', endpoint_url='{endpoint}').create_bucket(Bucket='raap')"),
        ])
        .envs(CREDS)
        .output()
        .unwrap();
    assert!(mk.status.success(), "{}", String::from_utf8_lossy(&mk.stderr));

    let publish = || {
        let out = Command::new(pipeline_bin())
            .args(["--json", "publish", "--memory"])
            .arg(&memory)
            .args(["--dataset", "s3://raap/memory/raap.lance", "--endpoint", &endpoint])
            .envs(CREDS)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let first = publish();
    assert_eq!(first["rows_added"], 18);
    assert_eq!(first["tasks_dataset"], "s3://raap/memory/raap.tasks.lance");
    let again = publish();
    assert_eq!(again["rows_added"], 0);
    assert_eq!(again["latest_version"], first["latest_version"]);

    let entries = raap_schemas::MemoryDir::open(&memory).unwrap().entries().unwrap();
    let report = analyst_check(
        &serde_json::json!({
            "uri": "s3://raap/memory/raap.lance",
            "storage_options": {
                "aws_endpoint": endpoint, "aws_allow_http": "true", "aws_region": "us-east-1",
                "aws_access_key_id": "raap-test", "aws_secret_access_key": "raap-test",
            },
            "vector": entries[0].embedding, "task_keys": [entries[0].task_key], "k": 3,
        }),
        tmp.path(),
    );
    assert_eq!(report["rows"], 18);
    assert_eq!(report["nearest"][0], serde_json::json!(entries[0].entry_id), "an entry is its own nearest");
}
