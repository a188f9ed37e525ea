<?xml version="1.0"?>
<!-- Not well-formed: the <link> element is never closed. -->
<robot name="broken">
  <link name="base">
</robot>
