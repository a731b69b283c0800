# A listener that raises on message 5, restarted by its policy.
name: crash
instances:
  talker: {type: "demo_components:Talker", attributes: {rate: 100}}
  listener:
    type: "demo_components:Listener"
    finite: true
    restart: on-failure
    max_restarts: 2
    backoff: 0.1
    attributes: {crash_at: 5, expect: 20}
connections:
  - {from: talker.count, to: listener.count}
