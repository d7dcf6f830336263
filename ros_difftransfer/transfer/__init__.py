"""One transfer run end to end, many targets at once, and the library of solved transfers."""
