"""Forces: the contact laws combined (``contact``), applied to grain pairs (``pairs``)
and to grains on walls (``walls``)."""
