"""The agent's interface, with no learning library: what a policy sees and how it acts.

``features`` is the observation and the action; ``policy`` turns a policy into a planner.
They sit above ``experiment`` (they read the scenario's truth and the metrics' definitions);
``fieldseek.envs`` wraps them in Gymnasium and PettingZoo, which only it imports.
"""
