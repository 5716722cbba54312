"""Object recognition and tracking on the glass: signatures, library, recognition, tracker."""
