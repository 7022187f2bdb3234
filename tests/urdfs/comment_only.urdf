<!-- BROKEN: this file has a comment but no root element. -->
