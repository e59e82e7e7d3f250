"""What a run's track and forces say: summaries, drag fits, the F1 / F2 test, the forces figure;
imports model/ and physics/ only."""
