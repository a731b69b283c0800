# A finite run that says it failed: the launch fails with it.
name: verdict
instances:
  verdict: {type: "demo_components:Verdict", attributes: {success: false}}
