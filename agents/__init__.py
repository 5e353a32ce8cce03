"""The assistant: dialogue, personalisation, closed-loop execution, explanations."""
